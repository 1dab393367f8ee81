"""``network.model = "ns3"``: ns-3 as the channel (``pip install 'zswarm[ns3]'``), lockstep.

The same ``[network.radio]`` inputs as the embedded model (zswarm.protocol.links.radio)
mapped onto ns-3's models: 802.11g ad hoc (AdhocWifiMac) on a YansWifiChannel,
log-distance loss (``reference_loss_db`` at 1 m, ``path_loss_exponent``) and Nakagami
fading (Rayleigh: m = 1; ``fading = "none"``: none), ``tx_power_dbm``, a noise figure that
puts the noise at ``noise_dbm`` over 20 MHz, ``sensitivity_dbm`` (RxSensitivity and the
preamble detection's minimum RSSI), ``carrier_sense_dbm`` (CcaSensitivity),
``energy_detect_dbm`` (CcaEdThreshold), a constant
``rate_mbps`` (DSSS 1, 2, 5.5, 11 or ERP-OFDM 6 to 54). ns-3 has no log-normal shadowing:
``shadowing_db`` is not applied (said once). Slot, DIFS, contention window and preambles
are ns-3's own 802.11g values (``slot_us``, ``difs_us``, ``eifs_us``, ``cw_slots``,
``preamble_us``, ``cca_delay_us`` and ``preamble_snr_db`` are the embedded model's
names for them); ``queue_frames`` is not applied (ns-3's Wi-Fi queue).

Every tick the world's positions go to the nodes, each live robot's pose goes out as a
UDP broadcast of its encoded size (ns-3 adds the 64 bytes of headers) at the tick's
start plus the same ``offer_spread_ms`` offset the embedded model draws, ns-3 runs to the
tick's end, and a frame is decided once its sender finished sending it (a frame that
never reached the air: after 1 s). ns-3 does not say why a frame was lost: one cause,
``lost``. Seeded from the scenario's seed with fixed random streams: equal runs give equal
decisions. One ns-3 simulation per process (the world's). Loading ns-3 takes 20 to 40 s.
"""
from __future__ import annotations

import atexit
import contextlib
import importlib
import importlib.util
import logging
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

import numpy as np

from zswarm.protocol.links.radio import Decided, RadioParams

log = logging.getLogger("zswarm.world")
TABLE = "radio"            # the [network.<table>] this model reads
KEYS: dict[str, Any] = {}  # no keys of its own
MEANINGS: dict[str, str] = {}
UNITS: dict[str, str] = {}
CAUSES = ("lost",)
TX_MARGIN_S = 1e-4
TIMEOUT_S = 1.0          # > ns-3's WifiMacQueue MaxDelay (500 ms)
THERMAL_20MHZ_DBM = -174.0 + 10 * math.log10(20e6)   # -100.99 dBm
RATES = {1.0: "DsssRate1Mbps", 2.0: "DsssRate2Mbps", 5.5: "DsssRate5_5Mbps",
         11.0: "DsssRate11Mbps", 6.0: "ErpOfdmRate6Mbps", 9.0: "ErpOfdmRate9Mbps",
         12.0: "ErpOfdmRate12Mbps", 18.0: "ErpOfdmRate18Mbps", 24.0: "ErpOfdmRate24Mbps",
         36.0: "ErpOfdmRate36Mbps", 48.0: "ErpOfdmRate48Mbps", 54.0: "ErpOfdmRate54Mbps"}
STREAM_OFFER = 0x7AD11


class Ns3Error(RuntimeError):
    """ns-3 cannot run this scenario (not installed, a rate it has no mode for): one line."""


_CPP = r"""
#include <unordered_map>
#include <vector>
#include <cmath>
namespace ns3ch {
using namespace ns3;
struct Frame { int src; int seq; double tsend; double txend; bool done; uint64_t uid;
               std::vector<std::pair<int,double>> rx; };
static std::vector<Frame> frames;
static std::vector<int> pending;              // ids of frames not yet reported
static std::unordered_map<uint64_t,int> byUid; // packet uid -> frame id
static std::unordered_map<uint64_t,int> byKey; // (seq<<20|src) -> frame id
static std::vector<int> ready;                // ids reported by last collect()
static NodeContainer nodes;
static std::vector<Ptr<Socket>> socks;
static uint32_t baseId = 0;
static int N = 0;
static int nTimeout = 0;               // frames reported without ever reaching the air
int timeouts() { return nTimeout; }

static void Recv(Ptr<Socket> s) {
  Ptr<Packet> p; uint8_t b[8];
  while ((p = s->Recv())) {
    if (p->GetSize() < 8) continue;
    p->CopyData(b, 8);
    uint32_t src, seq; std::memcpy(&src, b, 4); std::memcpy(&seq, b + 4, 4);
    auto it = byKey.find(((uint64_t)seq << 20) | src);
    if (it == byKey.end()) continue;
    int rxn = (int)(s->GetNode()->GetId() - baseId);
    Frame& f = frames[it->second];
    if (rxn == f.src) continue;
    bool dup = false; for (auto& r : f.rx) dup |= (r.first == rxn);
    if (!dup) f.rx.push_back({rxn, Simulator::Now().GetSeconds() - f.tsend});
  }
}
static void TxEnd(Ptr<const Packet> p) {
  auto it = byUid.find(p->GetUid());
  if (it != byUid.end() && frames[it->second].txend < 0)
    frames[it->second].txend = Simulator::Now().GetSeconds();
}
static void Send(int fid, uint32_t size) {
  Frame& f = frames[fid];
  std::vector<uint8_t> buf(std::max<uint32_t>(size, 8), 0);
  uint32_t src = f.src, seq = f.seq;
  std::memcpy(buf.data(), &src, 4); std::memcpy(buf.data() + 4, &seq, 4);
  Ptr<Packet> p = Create<Packet>(buf.data(), buf.size());
  byUid[p->GetUid()] = fid; f.uid = p->GetUid();
  socks[f.src]->SendTo(p, 0, InetSocketAddress(Ipv4Address("255.255.255.255"), 9));
}
void setup(int n, double txp, double refLoss, double expo, double nakM,
           double nf, double sens, double cca, double ed, const std::string& mode,
           uint32_t seed) {
  N = n; nTimeout = 0; frames.clear(); pending.clear(); byUid.clear(); byKey.clear(); socks.clear();
  RngSeedManager::SetSeed(1); RngSeedManager::SetRun(seed + 1);
  nodes = NodeContainer(); nodes.Create(n);
  baseId = nodes.Get(0)->GetId();
  YansWifiChannelHelper ch;
  ch.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
  ch.AddPropagationLoss("ns3::LogDistancePropagationLossModel", "Exponent", DoubleValue(expo),
                        "ReferenceDistance", DoubleValue(1.0), "ReferenceLoss", DoubleValue(refLoss));
  if (nakM > 0)
    ch.AddPropagationLoss("ns3::NakagamiPropagationLossModel", "m0", DoubleValue(nakM),
                          "m1", DoubleValue(nakM), "m2", DoubleValue(nakM));
  YansWifiPhyHelper phy;
  Ptr<YansWifiChannel> chan = ch.Create();
  phy.SetChannel(chan);
  phy.Set("TxPowerStart", DoubleValue(txp)); phy.Set("TxPowerEnd", DoubleValue(txp));
  phy.Set("RxNoiseFigure", DoubleValue(nf));
  phy.Set("RxSensitivity", DoubleValue(sens));
  phy.Set("CcaSensitivity", DoubleValue(cca));
  phy.Set("CcaEdThreshold", DoubleValue(ed));
  phy.SetPreambleDetectionModel("ns3::ThresholdPreambleDetectionModel",
                                "MinimumRssi", DoubleValue(sens));
  WifiHelper wifi; wifi.SetStandard(WIFI_STANDARD_80211g);
  wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager", "DataMode", StringValue(mode),
                               "ControlMode", StringValue(mode), "NonUnicastMode", StringValue(mode));
  WifiMacHelper mac; mac.SetType("ns3::AdhocWifiMac");
  NetDeviceContainer devs = wifi.Install(phy, mac, nodes);
  MobilityHelper mob; mob.SetMobilityModel("ns3::ConstantPositionMobilityModel"); mob.Install(nodes);
  InternetStackHelper inet; inet.Install(nodes);
  Ipv4AddressHelper addr; addr.SetBase("10.1.0.0", "255.255.0.0"); addr.Assign(devs);
  TrafficControlHelper tch; tch.Uninstall(devs);   // no fq_codel queue disc above wifi
  // fixed stream numbers: auto-assigned streams keep counting across simulations in one process
  ch.AssignStreams(chan, 0); wifi.AssignStreams(devs, 100); inet.AssignStreams(nodes, 100000);
  for (int k = 0; k < n; ++k) {
    Ptr<Socket> s = Socket::CreateSocket(nodes.Get(k), UdpSocketFactory::GetTypeId());
    s->SetAllowBroadcast(true);
    s->Bind(InetSocketAddress(Ipv4Address::GetAny(), 9));
    s->SetRecvCallback(MakeCallback(&Recv));
    socks.push_back(s);
    DynamicCast<WifiNetDevice>(devs.Get(k))->GetPhy()->TraceConnectWithoutContext(
        "PhyTxEnd", MakeCallback(&TxEnd));
  }
}
void offer(int tick, double dt, const double* xy, const int* sizes, const int* live,
           const double* offs) {
  double now = Simulator::Now().GetSeconds();
  for (int k = 0; k < N; ++k) {
    nodes.Get(k)->GetObject<MobilityModel>()->SetPosition(Vector(xy[2*k], xy[2*k+1], 0.0));
    if (!live[k]) continue;
    double t = tick * dt + offs[k];
    int fid = (int)frames.size();
    frames.push_back(Frame{k, tick, t, -1.0, false, ~0ull, {}});
    byKey[((uint64_t)tick << 20) | (uint64_t)k] = fid;
    pending.push_back(fid);
    Simulator::Schedule(Seconds(std::max(0.0, t - now)), &Send, fid, (uint32_t)sizes[k]);
  }
}
int advance(double tend, double margin, double timeout) {
  Simulator::Stop(Seconds(tend) - Simulator::Now()); Simulator::Run();
  ready.clear(); std::vector<int> still;
  for (int fid : pending) {
    Frame& f = frames[fid];
    if (f.txend >= 0 && f.txend + margin <= tend) ready.push_back(fid);
    else if (f.txend < 0 && f.tsend + timeout <= tend) { ready.push_back(fid); ++nTimeout; }
    else still.push_back(fid);
  }
  pending.swap(still);
  return (int)ready.size();
}
void fetch(int* src, int* seq, double* delay) {   // delay: ready.size() x N, prefilled NaN
  for (size_t i = 0; i < ready.size(); ++i) {
    Frame& f = frames[ready[i]];
    src[i] = f.src; seq[i] = f.seq; f.done = true;
    for (auto& r : f.rx) delay[i * N + r.first] = r.second;
    f.rx.clear(); f.rx.shrink_to_fit();
    byKey.erase(((uint64_t)f.seq << 20) | (uint64_t)f.src); byUid.erase(f.uid);
  }
}
void destroy() { Simulator::Destroy(); socks.clear(); nodes = NodeContainer(); }
}
"""


_loaded: list[Any] = []
_active: list[Ns3Channel | None] = [None]


def _ns3() -> Any:
    """The compiled helpers (ns-3 and cppyy loaded on first use)."""
    if not _loaded:
        log.warning("network.model = \"ns3\": loading ns-3 (20 to 40 s)")
        try:
            with _quiet_cling():
                _ = importlib.import_module("ns").ns   # loads libns3 and its headers into cppyy
        except ImportError:
            raise Ns3Error("network.model = \"ns3\" needs ns-3: pip install 'zswarm[ns3]'") from None
        cppyy = importlib.import_module("cppyy")         # untyped: imported by name
        if not hasattr(cppyy.gbl, "ns3ch"):
            cppyy.cppdef(_CPP)
        _loaded.append(cppyy.gbl.ns3ch)
        atexit.register(_close_active)
    return _loaded[0]


@contextlib.contextmanager
def _quiet_cling() -> Iterator[None]:
    """cling prints two "[runStaticInitializersOnce]: Failed to materialize symbols" lines
    on its process's stderr as ns-3's bindings load (harmless: ns-3 runs); those go, any
    other line it prints is logged."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            for line in tmp.read().decode(errors="replace").splitlines():
                if line.strip() and "runStaticInitializersOnce" not in line:
                    log.warning("ns-3: %s", line)


def _close_active() -> None:
    if _active[0] is not None:
        _active[0].close()


class Ns3Channel:
    """ns-3's channel, with the embedded model's ``offer`` and ``advance``."""

    def __init__(self, params: RadioParams, n: int, *, seed: int, dt_s: float) -> None:
        rate = RATES.get(float(params.rate_mbps))
        if rate is None:
            raise Ns3Error(f"network.radio.rate_mbps: ns-3's 802.11g has no rate {params.rate_mbps:g} "
                           f"(it has {', '.join(f'{r:g}' for r in RATES)})")
        c = _ns3()
        if _active[0] is not None:
            _active[0].close()
        if params.shadowing_db:
            log.warning("network.model = \"ns3\": network.radio.shadowing_db is not applied "
                        "(ns-3 has no log-normal shadowing)")
        m = {"none": 0.0, "rayleigh": 1.0}.get(params.fading, params.nakagami_m)
        c.setup(int(n), float(params.tx_power_dbm), float(params.reference_loss_db),
                float(params.path_loss_exponent), float(m),
                float(params.noise_dbm - THERMAL_20MHZ_DBM),
                float(params.sensitivity_dbm), float(params.carrier_sense_dbm),
                float(params.energy_detect_dbm), rate, int(seed) & 0x7FFFFFFF)
        self.c, self.p, self.n, self.dt_s, self.tick = c, params, int(n), float(dt_s), -1
        self.rng = np.random.Generator(np.random.PCG64(
            np.random.SeedSequence([seed & (2**63 - 1), STREAM_OFFER])))
        self.dist = np.zeros((self.n, self.n))
        _active[0] = self

    def offer(self, tick: int, xy: np.ndarray, sizes: list[int], live: np.ndarray) -> list[Decided]:
        self.tick = int(tick)
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(self.n, 2)
        self.dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        offsets = self.rng.random(self.n) * (self.p.offer_spread_ms * 1e-3)
        self.c.offer(self.tick, self.dt_s, xy.ravel(), np.ascontiguousarray(sizes, dtype=np.int32),
                     np.ascontiguousarray(live, dtype=np.int32), offsets)
        return []

    def advance(self) -> list[Decided]:
        k = self.c.advance((self.tick + 1) * self.dt_s, TX_MARGIN_S, TIMEOUT_S)
        if k == 0:
            return []
        src = np.zeros(k, np.int32)
        seq = np.zeros(k, np.int32)
        delay = np.full((k, self.n), np.nan)
        self.c.fetch(src, seq, delay)
        out = []
        for i in range(k):
            cause = np.isnan(delay[i]).astype(np.int8)
            cause[src[i]] = 0
            out.append(Decided(src=int(src[i]), seq=int(seq[i]), delay_s=delay[i], cause=cause))
        out.sort(key=lambda d: (d.src, d.seq))
        return out

    def close(self) -> None:
        if _active[0] is self:
            self.c.destroy()
            _active[0] = None


NOT_APPLIED = ("slot_us", "difs_us", "eifs_us", "cw_slots", "preamble_us", "cca_delay_us", "preamble_snr_db",
               "queue_frames", "bandwidth_mhz", "overhead_bytes")   # ns-3's own 802.11g values


def problem(table: dict[str, Any]) -> str | None:
    """What makes the scenario unrunnable on ns-3, at load (zswarm.protocol.links.models)."""
    from zswarm.protocol.links import radio
    for key in NOT_APPLIED:
        if key in table and table[key] != radio.KEYS[key].default:
            return (f"network.radio.{key}: ns-3 uses its own 802.11g value (leave it at its default); "
                    f"set it only with network.model = \"radio\"")
    if float(table["rate_mbps"]) not in RATES:
        return (f"network.radio.rate_mbps: ns-3's 802.11g has no rate {table['rate_mbps']:g} "
                f"(it has {', '.join(f'{r:g}' for r in RATES)})")
    if importlib.util.find_spec("ns") is None:
        return "network.model: \"ns3\" needs ns-3, not installed here: pip install 'zswarm[ns3]'"
    return None


def channel(table: dict[str, Any], n: int, *, seed: int, dt_s: float) -> Ns3Channel:
    """The model's channel from ``[network.radio]`` (zswarm.protocol.links.models)."""
    return Ns3Channel(RadioParams.of(table), n, seed=seed, dt_s=dt_s)
