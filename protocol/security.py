"""Closed runs: per-run credentials (Zenoh user/password authentication) and an access
policy on the world's router, so that robot i may publish only its own pose, command and report
keys and subscribe only to what it needs, and nothing else may publish commands at all.

A credentials bundle is a JSON file ``{"run_id": ..., "users": {"robot2": "<password>",
"launcher": "<password>"}}`` written readable by its owner only. A run writes
``credentials/`` into its run directory (``write_credentials``): ``world.json`` with every
secret (the world's router checks them all), ``launcher.json`` with the launcher's, and
``robot-<id>.json`` with robot <id>'s secret alone, so a robot host given its own file
cannot log in as any other robot or as the launcher; and, for a run that takes goals from
ROS 2, ``ros2.env`` with the ROS 2 side's secret (``ZENOH_CONFIG_OVERRIDE`` for its
sessions; the bridge's router admits no other, the swarm's router not that one).
"""
from __future__ import annotations

import json
import os
import secrets
import stat
import tempfile
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from zswarm.protocol.keys import Keys

if TYPE_CHECKING:
    import zenoh

ACL_MESSAGES_OUT = ["put", "delete", "liveliness_token", "declare_subscriber",
                    "declare_liveliness_subscriber"]


def robot_user(robot_id: int) -> str:
    return f"robot{int(robot_id)}"


def make_bundle(run_id: str, robot_ids: Iterable[int]) -> dict[str, Any]:
    """Every user's password and Zenoh session id. The access policy binds each user to its
    session id too, and a router admits one session per id at a time: a second session
    logging in as robot i is refused while robot i is connected."""
    names = [robot_user(r) for r in robot_ids] + ["launcher"]
    return {"run_id": run_id, "users": {u: secrets.token_urlsafe(18) for u in names},
            "zids": {u: _zid() for u in names}}


ROS2_USER = "ros2"
ROS2_ENV = "ros2.env"


def add_ros2(bundle: dict[str, Any]) -> None:
    """A secret for the ROS 2 side of a closed run that takes goals (``--ros2-goals``):
    kept apart from ``users``, so the swarm's router never admits it."""
    bundle["ros2"] = secrets.token_urlsafe(18)


def ros2_override(bundle: dict[str, Any]) -> str:
    """The ``ZENOH_CONFIG_OVERRIDE`` a ROS 2 session (rmw_zenoh, zenoh-ros2-sdk) sets to log
    in to the bridge of a closed run."""
    return (f'transport/auth/usrpwd/user={json.dumps(ROS2_USER)};'
            f'transport/auth/usrpwd/password={json.dumps(bundle["ros2"])}')


def _zid() -> str:
    """A random 16-byte Zenoh session id as hex (never all zeros, never a leading zero
    nibble: Zenoh prints ids without leading zeros)."""
    return secrets.choice("123456789abcdef") + secrets.token_hex(15) + secrets.choice("0123456789abcdef")


def write_bundle(path: str, bundle: dict[str, Any]) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(bundle, fh, indent=2)


class CredentialsError(ValueError):
    pass


# set (to "1") by --allow-readable-secrets: a secret file others can read is taken anyway
ALLOW_READABLE_ENV = "ZSWARM_ALLOW_READABLE_SECRETS"


def check_private(path: str, flag: str) -> None:
    """Refuse a secret (a credentials bundle, a private key) that anyone but its owner may
    read or write, as ssh refuses such a key; ``--allow-readable-secrets`` takes it
    knowingly."""
    if os.environ.get(ALLOW_READABLE_ENV) == "1":
        return
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except OSError as exc:
        raise CredentialsError(f"{flag} {path}: cannot read it ({exc.strerror})") from None
    if mode & 0o077:
        raise CredentialsError(
            f"{flag} {path}: permissions {mode:04o} are too open (it holds a secret that "
            f"others on this host can read); chmod 600 {path}, or give "
            "--allow-readable-secrets to take it anyway")


CREDENTIALS_DIR = "credentials"


def only(bundle: dict[str, Any], user: str) -> dict[str, Any]:
    """The bundle with one user's secret (and session id) and nothing else."""
    out = {"run_id": bundle["run_id"], "users": {user: bundle["users"][user]}}
    if user in bundle.get("zids", {}):
        out["zids"] = {user: bundle["zids"][user]}
    return out


def robot_file(directory: str, robot_id: int) -> str:
    return os.path.join(directory, f"robot-{int(robot_id)}.json")


def write_credentials(run_dir: str, bundle: dict[str, Any], robot_ids: Iterable[int]) -> str:
    """``run_dir/credentials/``: world.json (every secret), launcher.json and one
    robot-<id>.json per robot, each with that robot's secret only; the directory and its
    files readable by their owner only. It appears whole (written aside, then renamed).
    Returns its path."""
    final = os.path.join(run_dir, CREDENTIALS_DIR)
    tmp = tempfile.mkdtemp(prefix=".tmp-credentials-", dir=run_dir)     # mode 0700
    try:
        write_bundle(os.path.join(tmp, "world.json"), bundle)
        write_bundle(os.path.join(tmp, "launcher.json"), only(bundle, "launcher"))
        for rid in robot_ids:
            write_bundle(robot_file(tmp, rid), only(bundle, robot_user(rid)))
        if "ros2" in bundle:              # for the ROS 2 side's shell: `. ros2.env`
            fd = os.open(os.path.join(tmp, ROS2_ENV), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(f"export ZENOH_CONFIG_OVERRIDE='{ros2_override(bundle)}'\n")
        os.replace(tmp, final)
    except BaseException:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def read_bundle(path: str) -> dict[str, Any]:
    check_private(path, "--credentials")
    try:
        with open(path, encoding="utf-8") as fh:
            bundle = json.load(fh)
    except (OSError, ValueError) as exc:
        raise CredentialsError(f"--credentials {path}: cannot read it ({exc})") from None
    if not (isinstance(bundle, dict) and isinstance(bundle.get("users"), dict)
            and isinstance(bundle.get("run_id"), str)):
        raise CredentialsError(f"--credentials {path}: not a zswarm credentials bundle")
    return bundle


def _rule(rid: str, msgs: list[str], keys: list[str], flow: str) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": msgs, "key_exprs": keys}


def _subject(user: str, zids: dict[str, Any], certificates: bool = False) -> dict[str, Any]:
    """A user's ACL subject: its username and, when the bundle has one, its session id
    (both must match: the password alone, in another session, gets nothing); with mutual
    TLS also its certificate's common name (``zswarm certs`` names robot i's ``robot<i>``;
    the launcher's, ``launcher``, is a name it issues to no one: over TLS no session can
    be the launcher, whose role `zswarm world` does not need)."""
    subject = {"id": user, "usernames": [user]}
    if user in zids:
        subject["zids"] = [zids[user]]
    if certificates:
        subject["cert_common_names"] = [user]
    return subject


def access_policy(keys: Keys, robot_ids: Iterable[int], zids: dict[str, Any] | None = None, *,
                  certificates: bool = False) -> dict[str, Any]:
    """The router's access_control section: default deny, then what each may do."""
    zids = zids or {}
    rules, subjects, policies = [], [], []
    everything = [f"{keys.base}/**"]
    rules.append(_rule("out", ACL_MESSAGES_OUT, everything, "egress"))
    for r in robot_ids:
        u = robot_user(r)
        rules += [
            _rule(f"{u}-put", ["put"], [keys.pose(r), keys.cmd(r), keys.report(r)], "ingress"),
            _rule(f"{u}-sub", ["declare_subscriber"], [keys.state(r), keys.pose_all], "ingress"),
            _rule(f"{u}-live", ["declare_liveliness_subscriber", "liveliness_query"], [keys.alive_all],
                  "ingress"),
            _rule(f"{u}-token", ["liveliness_token"], [keys.alive_robot(r)], "ingress"),
        ]
        subjects.append(_subject(u, zids, certificates))
        policies.append({"rules": ["out", f"{u}-put", f"{u}-sub", f"{u}-live", f"{u}-token"],
                         "subjects": [u]})
    rules += [_rule("launcher-sub", ["declare_subscriber"], [keys.status, keys.events], "ingress"),
              _rule("launcher-live", ["declare_liveliness_subscriber", "liveliness_query"],
                    [keys.alive_all], "ingress"),
              _rule("launcher-token", ["liveliness_token"], [keys.alive_launcher], "ingress")]
    subjects.append(_subject("launcher", zids, certificates))
    policies.append({"rules": ["out", "launcher-sub", "launcher-live", "launcher-token"],
                     "subjects": ["launcher"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


PROC_FD = "/proc/self/fd/"


def private_file(text: str, prefix: str) -> str:
    """A secret for Zenoh to read by path, that never outlives this process: written to a
    private temporary file that is unlinked at once and read through its open descriptor
    (``/proc/self/fd/N``, Linux), so no kill, SIGKILL included, leaves it on disk. Where
    there is no /proc the file's own path (``forget`` removes it). ``forget`` closes it."""
    fd, path = tempfile.mkstemp(prefix=prefix, suffix=".txt")
    os.write(fd, text.encode())
    if os.path.isdir(PROC_FD):
        os.unlink(path)
        return f"{PROC_FD}{fd}"
    os.close(fd)
    return path


def forget(path: str | None) -> None:
    """The secret of ``private_file`` gone: its descriptor closed, or its file removed."""
    if not path:
        return
    if path.startswith(PROC_FD):
        try:
            os.close(int(path[len(PROC_FD):]))
        except (OSError, ValueError):
            pass
        return
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def secure_hub(conf: zenoh.Config, bundle: dict[str, Any], robot_ids: Iterable[int], *,
               certificates: bool = False) -> str:
    """Add authentication and the access policy to the world's config. Returns the path
    by which Zenoh reads the password dictionary (``private_file``: on no disk once this
    returns; the caller ``forget``s it once the router has opened)."""
    path = private_file("".join(f"{user}:{pw}\n" for user, pw in bundle["users"].items()),
                        "zswarm-users-")
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(path))
    conf.insert_json5("access_control", json.dumps(access_policy(
        Keys(bundle["run_id"]), robot_ids, bundle.get("zids"), certificates=certificates)))
    return path


def check_closed_client(conf: zenoh.Config) -> None:
    """A closed run's robot or launcher is a client of the world's router: a peer (with
    gossip) reaches other sessions past the router's access policy. CredentialsError in
    one line otherwise."""
    mode = json.loads(conf.get_json("mode"))
    if mode != "client":
        raise CredentialsError(f"zenoh config: mode {mode!r} in a closed run: sessions other than "
                               "clients of the world's router can reach one another past its access "
                               "policy; use mode \"client\" (or --open for a run without one)")


def secure_client(conf: zenoh.Config, bundle: dict[str, Any], user: str) -> None:
    if user not in bundle["users"]:
        held = ", ".join(sorted(bundle["users"])) or "none"
        raise CredentialsError(f"--credentials: this file holds no secret for {user!r} (it holds: "
                               f"{held}); give {user.replace('robot', 'robot-')}.json from the "
                               "world's credentials/")
    check_closed_client(conf)
    conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
    conf.insert_json5("transport/auth/usrpwd/password", json.dumps(bundle["users"][user]))
    zid = bundle.get("zids", {}).get(user)
    if zid:
        conf.insert_json5("id", json.dumps(zid))


def host_folder(tls_dir: str, host: str) -> str:
    """The folder of one host's files: ``tls_dir/host`` when ``tls_dir`` is the whole of
    what ``zswarm certs`` made (one folder per host), else ``tls_dir`` itself (the folder
    a host was given)."""
    inner = os.path.join(tls_dir, host)
    return inner if os.path.isdir(inner) else tls_dir


def _tls_files(tls_dir: str, names: Sequence[str]) -> list[str]:
    paths = [os.path.abspath(os.path.join(tls_dir, n)) for n in names]
    missing = [os.path.basename(p) for p in paths if not os.path.exists(p)]
    if missing:
        raise CredentialsError(f"--tls {tls_dir}: missing {', '.join(missing)} "
                               "(make them with zswarm certs)")
    for p in paths:
        if p.endswith(".key"):
            check_private(p, "--tls")
    return paths


def _check_tls_endpoints(endpoints: Sequence[str], flag: str) -> None:
    plain = [e for e in endpoints if not e.startswith("tls/")]
    if plain:
        raise CredentialsError(f"--tls: {flag} must be tls/HOST:PORT endpoints, got {' '.join(plain)}")


def _merged_endpoints(conf: zenoh.Config, key: str) -> list[str]:
    """The endpoints the session will use (a user's --zenoh-config may add to ours)."""
    value = json.loads(conf.get_json(key))
    if isinstance(value, dict):                    # per mode: {"router": [...], ...}
        value = [e for v in value.values() for e in (v or [])]
    return [str(e) for e in (value or [])]


def tls_hub(conf: zenoh.Config, tls_dir: str, listen: Sequence[str]) -> None:
    """Mutual TLS on the world's router: its certificate, and robots' certificates checked
    against the swarm's CA (``zswarm certs``). Every endpoint it will listen on must be
    TLS, the flags' and a --zenoh-config's alike."""
    _check_tls_endpoints(listen, "--listen")
    _check_tls_endpoints(_merged_endpoints(conf, "listen/endpoints"),
                         "the merged config's listen endpoints")
    ca, cert, key = _tls_files(host_folder(tls_dir, "world"), ("ca.pem", "world.pem", "world.key"))
    for name, value in (("root_ca_certificate", ca), ("listen_certificate", cert),
                        ("listen_private_key", key)):
        conf.insert_json5(f"transport/link/tls/{name}", json.dumps(value))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")


def tls_client(conf: zenoh.Config, tls_dir: str, connect: Sequence[str], robot_id: int) -> None:
    """Mutual TLS for robot ``robot_id``: the world's certificate checked against the CA and
    the name in the endpoint, and the robot's own certificate shown to the world."""
    _check_tls_endpoints(connect, "--connect")
    _check_tls_endpoints(_merged_endpoints(conf, "connect/endpoints"),
                         "the merged config's connect endpoints")
    ca, cert, key = _tls_files(host_folder(tls_dir, f"robot-{int(robot_id)}"),
                               ("ca.pem", f"robot-{int(robot_id)}.pem", f"robot-{int(robot_id)}.key"))
    for name, value in (("root_ca_certificate", ca), ("connect_certificate", cert),
                        ("connect_private_key", key)):
        conf.insert_json5(f"transport/link/tls/{name}", json.dumps(value))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
