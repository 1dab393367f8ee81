"""--zenoh-config: a user's standard JSON5 file under our settings, and the refusals."""
import json

import pytest

from zswarm.protocol.session import SessionConfigError, client_config, merged_config


def write(tmp_path, text):
    p = tmp_path / "z.json5"
    p.write_text(text)
    return str(p)


def test_ours_fill_only_what_the_user_left_unset(tmp_path):
    path = write(tmp_path, '{ connect: { timeout_ms: 2500 }, transport: { link: { tx: { lease: 3000 } } } }')
    conf = client_config(["tcp/127.0.0.1:7447"], lease_ms=1000, path=path)
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(conf.get_json("connect/timeout_ms")) == 2500          # the user's
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 3000     # the user's
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False  # ours
    plain = client_config(["tcp/127.0.0.1:7447"], lease_ms=1000)
    assert json.loads(plain.get_json("transport/link/tx/lease")) == 1000


@pytest.mark.parametrize("role,text,message", [
    ("client", '{ mode: "peer", scouting: { gossip: { enabled: false } } }', "do not forward"),
    ("hub", '{ mode: "client" }', "must be a router"),
])
def test_configs_that_cannot_carry_the_swarm_are_refused(tmp_path, role, text, message):
    with pytest.raises(SessionConfigError, match=message) as err:
        merged_config(write(tmp_path, text), role, ["tcp/127.0.0.1:7447"])
    assert "\n" not in str(err.value)


def test_refusals_without_endpoints_and_unreadable_files(tmp_path):
    with pytest.raises(SessionConfigError, match="connect endpoints"):
        client_config([])
    with pytest.raises(SessionConfigError, match="--zenoh-config"):
        merged_config(write(tmp_path, "{ this is not json5"), "client", ["tcp/127.0.0.1:7447"])


def test_cli_refuses_a_bad_config_in_one_line(tmp_path):
    from tests.conftest import SCENARIOS, zswarm
    path = write(tmp_path, '{ mode: "peer", scouting: { gossip: { enabled: false } } }')
    proc = zswarm("run", f"{SCENARIOS}/paper_potential.toml", "--out", str(tmp_path / "x"),
                  "--zenoh-config", path)
    assert proc.returncode == 2 and "do not forward" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
