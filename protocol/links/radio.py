"""``network.model = "radio"``: a shared 2.4 GHz channel, in pure maths (numpy, no I/O).
Its keys and parameters are here; its event loop is zswarm.protocol.links.dcf.

Every robot's pose of tick k is one broadcast frame offered at ``k dt`` (a lockstep tick's
poses go out together). A frame from s reaches r with

- received power ``P = tx_power - PL(d) - S_sr + F`` dBm: log-distance path loss
  ``PL(d) = reference_loss_db + 10 n log10(d / 1 m)`` (d at least 1 m), log-normal
  shadowing ``S`` per pair of robots (the same both ways; an AR(1) process in time with
  time constant ``shadowing_corr_s``) and per-frame fading ``F`` (none, Rayleigh, or
  Nakagami-m: a Gamma(m, 1/m) power gain);
- its airtime: ``preamble_us`` and the bits of the encoded pose and ``overhead_bytes`` at
  ``rate_mbps`` (at the OFDM rates in whole 4 us symbols, with 22 service and tail bits);
- channel access as 802.11's broadcast DCF, each robot as it hears the medium (busy
  while a frame it locked onto above ``carrier_sense_dbm`` is on the air, or any frame it
  receives above ``energy_detect_dbm``): a frame that finds the medium idle
  goes after DIFS; a backoff counter of 0 to ``cw_slots`` slots counts down while the
  medium has been idle for DIFS (``eifs_us`` after a frame the robot failed to decode)
  and freezes while it is busy, drawn anew after each of the robot's own frames
  (post-backoff) and for a frame that finds the medium busy; a frame another sender began
  less than ``cca_delay_us`` earlier is not yet heard (two counters that end in one slot
  collide). Broadcasts have no acknowledgement and no retry;
- reception when the receiver locks onto the frame as it starts (above
  ``sensitivity_dbm``, SINR then at least ``preamble_snr_db``, not sending, not locked onto
  another frame: a radio decodes one frame at a time), is not itself on the air during it,
  and a draw passes its error rate from the SINR (noise ``noise_dbm`` plus every frame
  overlapping it at the receiver):
  ``PER = 1 - (1 - BER)^bits`` with ``BER = Q(sqrt(2 SINR B / R))`` (BPSK at rate R in
  bandwidth B: the 6 Mbit/s OFDM rate's ~4 dB threshold and 1 Mbit/s DSSS's gain);
- a sender's queue of ``queue_frames`` (a frame arriving to a full queue is lost); a
  tick's poses join their queues at uniform offsets within ``offer_spread_ms`` of the
  tick's start (robots publish as their processing ends).

Delay = queueing + access + airtime + propagation (d / c). Every draw is a pure function of
(seed, tick or frame, stream): equal runs, equal decisions. Drop causes (the ledger):
``signal`` (would fail without interference: distance, shadowing, fading), ``collision``
(fails only because of overlapping frames, or the receiver was sending), ``queue``.

Defaults: 802.11g ad hoc at 6 Mbit/s on channel 6 (2.437 GHz), 16 dBm (ns-3's default
transmit power), free-space loss at 1 m (40.2 dB), exponent 3 (an outdoor site with
clutter), 4 dB shadowing, Rayleigh fading, thermal noise of 20 MHz with a 7 dB noise figure
(-94 dBm), carrier sense and preamble detection at -82 dBm (4 dB preamble SINR, 4 us to
detect), energy detection at -62 dBm, 802.11g's long slot of 20 us, DIFS 50 us and EIFS
364 us (ns-3's 802.11g), CWmin 15, 64 bytes of MAC, LLC, IP and UDP headers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from zswarm.protocol.links.dcf import (
    CAUSE_CODES,
    COLLISION,
    DELIVERED,
    LIGHT_MPS,
    QUEUE,
    SIGNAL,
    Decided,
    RadioChannel,
)
from zswarm.protocol.schema import F, non_negative, positive

__all__ = ["CAUSES", "CAUSE_CODES", "COLLISION", "DELIVERED", "KEYS", "LIGHT_MPS", "MEANINGS", "QUEUE",
           "SIGNAL", "UNITS", "Decided", "RadioChannel", "RadioParams", "channel"]

DSSS_RATES_MBPS = (1.0, 2.0, 5.5, 11.0)
CAUSES = ("signal", "collision", "queue")

KEYS = {
    "tx_power_dbm": F("float", 16.0),
    "reference_loss_db": F("float", 40.2, non_negative),
    "path_loss_exponent": F("float", 3.0, positive),
    "shadowing_db": F("float", 4.0, non_negative),
    "shadowing_corr_s": F("float", 2.0, positive),
    "fading": F("enum", "rayleigh", choices=("none", "rayleigh", "nakagami")),
    "nakagami_m": F("float", 1.0, positive),
    "noise_dbm": F("float", -94.0),
    "sensitivity_dbm": F("float", -82.0),
    "carrier_sense_dbm": F("float", -82.0),
    "energy_detect_dbm": F("float", -62.0),
    "rate_mbps": F("float", 6.0, positive),
    "bandwidth_mhz": F("float", 20.0, positive),
    "overhead_bytes": F("int", 64, non_negative),
    "preamble_us": F("float", None, non_negative),
    "slot_us": F("float", 20.0, positive),
    "cca_delay_us": F("float", 4.0, non_negative),
    "difs_us": F("float", 50.0, non_negative),
    "eifs_us": F("float", 364.0, non_negative),
    "cw_slots": F("int", 15, non_negative),
    "queue_frames": F("int", 50, positive),
    "preamble_snr_db": F("float", 4.0),
    "offer_spread_ms": F("float", 5.0, non_negative),
}
MEANINGS = {
    "tx_power_dbm": "every robot's transmit power",
    "reference_loss_db": "path loss at 1 m",
    "path_loss_exponent": "log-distance exponent n: the loss grows by 10 n dB per decade",
    "shadowing_db": "log-normal shadowing's standard deviation, per pair of robots",
    "shadowing_corr_s": "the shadowing's time constant (AR(1): correlation exp(-dt / this))",
    "fading": "per-frame fading of the received power",
    "nakagami_m": "Nakagami's m (1: Rayleigh; larger: milder) with fading = \"nakagami\"",
    "noise_dbm": "noise power in the band at the receiver",
    "sensitivity_dbm": "a frame received below this is not detected",
    "carrier_sense_dbm": "a robot defers to a frame it locks onto (its preamble detected) above this",
    "energy_detect_dbm": "a robot defers to any frame it receives above this, locked onto or not",
    "rate_mbps": "the PHY rate every frame is sent at",
    "bandwidth_mhz": "the channel's bandwidth (the error model's B)",
    "overhead_bytes": "headers added to each encoded pose (MAC, LLC, IP, UDP)",
    "preamble_us": ("PHY preamble and header time of each frame (default: 192 at the DSSS rates 1, 2, "
                    "5.5 and 11 Mbit/s, long preamble; else 26, OFDM's 20 and ERP's 6 us extension)"),
    "slot_us": "the backoff slot",
    "cca_delay_us": ("a frame is heard busy this long after it starts (ns-3's preamble detection): a "
                     "sender starting within it collides"),
    "difs_us": "idle time a sender waits before its backoff",
    "eifs_us": ("idle time a robot waits instead of DIFS after a frame it failed to decode (802.11g: SIFS, "
                "an ACK at 1 Mbit/s and DIFS)"),
    "cw_slots": "the backoff is drawn from 0 to this many slots",
    "queue_frames": "frames a sender's queue holds; a frame arriving to a full queue is lost",
    "preamble_snr_db": ("a receiver locks onto a frame whose SINR as it starts is at least this (ns-3's "
                        "preamble detection threshold); it decodes one frame at a time"),
    "offer_spread_ms": ("each pose is queued at a uniform offset in [0, this) after its tick's start "
                        "(robots publish as their processing ends, not in one instant)"),
}
UNITS = {"tx_power_dbm": "dBm", "reference_loss_db": "dB", "shadowing_db": "dB",
         "shadowing_corr_s": "s", "noise_dbm": "dBm", "sensitivity_dbm": "dBm",
         "carrier_sense_dbm": "dBm", "energy_detect_dbm": "dBm", "rate_mbps": "Mbit/s",
         "bandwidth_mhz": "MHz",
         "overhead_bytes": "bytes", "preamble_us": "us", "slot_us": "us", "cca_delay_us": "us",
         "difs_us": "us", "eifs_us": "us",
         "queue_frames": "frames", "offer_spread_ms": "ms", "preamble_snr_db": "dB"}


@dataclass(frozen=True, slots=True, kw_only=True)
class RadioParams:
    """``[network.radio]``, parsed once."""
    tx_power_dbm: float
    reference_loss_db: float
    path_loss_exponent: float
    shadowing_db: float
    shadowing_corr_s: float
    fading: str
    nakagami_m: float
    noise_dbm: float
    sensitivity_dbm: float
    carrier_sense_dbm: float
    energy_detect_dbm: float
    rate_mbps: float
    bandwidth_mhz: float
    overhead_bytes: int
    preamble_us: float | None
    slot_us: float
    cca_delay_us: float
    difs_us: float
    eifs_us: float
    cw_slots: int
    queue_frames: int
    preamble_snr_db: float
    offer_spread_ms: float

    @classmethod
    def of(cls, table: dict[str, Any]) -> RadioParams:
        values: dict[str, Any] = {f.name: table.get(f.name) for f in fields(cls)}   # unset: None
        return cls(**values)

    @property
    def preamble_s(self) -> float:
        if self.preamble_us is not None:
            return self.preamble_us * 1e-6
        return (192.0 if self.rate_mbps in DSSS_RATES_MBPS else 26.0) * 1e-6

    def airtime_s(self, size_bytes: int) -> float:
        """Preamble and payload: at the DSSS rates the bits at the rate; at the OFDM rates
        whole 4 us symbols of 4 x rate bits, with the 16 service and 6 tail bits."""
        bits = 8.0 * (size_bytes + self.overhead_bytes)
        if self.rate_mbps in DSSS_RATES_MBPS:
            return self.preamble_s + bits / (self.rate_mbps * 1e6)
        return self.preamble_s + 4e-6 * math.ceil((22.0 + bits) / (4.0 * self.rate_mbps) - 1e-9)


def channel(table: dict[str, Any], n: int, *, seed: int, dt_s: float) -> RadioChannel:
    """The model's channel from its ``[network.radio]`` table (zswarm.protocol.links.models)."""
    return RadioChannel(RadioParams.of(table), n, seed=seed, dt_s=dt_s)
