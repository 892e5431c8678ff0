"""Deployment configs (``server/configs/``, shown in docs/deployment.md): they load, TLS +
user/password works, and the access-control example lets an observer account watch the state
but refuses its commands."""

from __future__ import annotations

import secrets
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from server import protocol as proto
from server.zenoh_config import backend_config, client_config
from tests.server.harness import READY_TIMEOUT_S, ROOT, BackendProcess, Client, free_port, wait_for

pytestmark = pytest.mark.timeout(300)
CONFIGS = ROOT / "server" / "configs"


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.json5")))
def test_example_configs_load_loopback_safe(name: str) -> None:
    for build in (backend_config, client_config):
        config = build(file=CONFIGS / name)
        assert config.get_json("scouting/multicast/enabled") == "false"
        assert config.get_json("mode") == '"peer"'


def adapt(name: str, tmp: Path, replacements: dict[str, str]) -> Path:
    """A copy of an example config with endpoints, paths and passwords replaced."""
    text = (CONFIGS / name).read_text()
    for old, new in replacements.items():
        assert old in text, (name, old)
        text = text.replace(old, new)
    out = tmp / name
    out.write_text(text)
    return out


def accounts(tmp: Path) -> dict[str, str]:
    passwords = {"operator": secrets.token_hex(8), "observer": secrets.token_hex(8)}
    users = tmp / "magcap-users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in passwords.items()))
    return passwords


def console_config(tmp: Path, port: int, user: str, password: str, name: str) -> zenoh.Config:
    path = adapt(
        "acl-console.json5",
        tmp / name,
        {
            "tcp/127.0.0.1:7447": f"tcp/127.0.0.1:{port}",
            'user: "observer"': f'user: "{user}"',
            "CHANGE-ME": password,
        },
    )
    return client_config(file=path)


def test_observer_account_may_watch_but_its_commands_are_refused(tmp_path: Path) -> None:
    port = free_port()
    passwords = accounts(tmp_path)
    for sub in ("observer", "operator", "intruder"):
        (tmp_path / sub).mkdir()
    config = adapt(
        "acl-backend.json5",
        tmp_path,
        {
            "tcp/127.0.0.1:7447": f"tcp/127.0.0.1:{port}",
            '"magcap-users.txt"': f'"{tmp_path / "magcap-users.txt"}"',
        },
    )
    proc = BackendProcess(port, ["--zenoh-config", str(config)], tmp_path / "acl.log").start()
    try:
        observer_cfg = console_config(tmp_path, port, "observer", passwords["observer"], "observer")
        operator_cfg = console_config(tmp_path, port, "operator", passwords["operator"], "operator")
        with (
            Client(port, "watcher", config=observer_cfg) as observer,
            Client(port, "pilot", config=operator_cfg) as operator,
        ):
            # Both see the state.
            observer.wait_state(lambda s: True, READY_TIMEOUT_S)
            operator.wait_state(lambda s: True, READY_TIMEOUT_S)
            # The observer's commands never reach the queryable: no acknowledgement at all.
            for name, body in [
                ("lease", b'{"client": "watcher", "action": "take"}'),
                ("jog", b'{"client": "watcher", "seq": 1, "kind": "position",'
                        b' "frame": "world", "delta": [0, 0, 0.001]}'),
                ("estop", b'{"client": "watcher", "seq": 2}'),
            ]:  # fmt: skip
                replies = observer.ask_raw(name, body, timeout_s=2.0)
                assert [r for r in replies if r.ok is not None] == [], (name, replies)
            assert observer.latest().lease is None and not observer.latest().estop
            # The operator's are accepted.
            operator.take_lease()
            reply = operator.jog("position", (0.0, 0.0, 0.0))
            assert reply.accepted and reply.w_now is not None
            observer.wait_state(lambda s: s.lease == "pilot")
            # The observer's events stream shows only the operator's decisions.
            wait_for(lambda: any(e.client == "pilot" for e in observer.events), "an event")
            assert all(e.client != "watcher" for e in observer.events)
        # A wrong password does not get in at all.
        intruder = console_config(tmp_path, port, "operator", "wrong", "intruder")
        intruder.insert_json5("connect/timeout_ms", "1500")
        intruder.insert_json5("connect/exit_on_failure", "true")
        with pytest.raises(zenoh.ZError):
            zenoh.open(intruder)
        assert proc.alive(), proc.log()
    finally:
        assert proc.stop() == 0, proc.log()


def make_certs(tmp: Path) -> Path:
    """A CA and a backend certificate for localhost / 127.0.0.1 (openssl)."""
    certs = tmp / "certs"
    certs.mkdir()
    (certs / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes"
    for command in (
        f"req -x509 {key} -keyout ca-key.pem -out ca-cert.pem -days 2 -subj /CN=magcap-ca",
        f"req {key} -keyout backend-key.pem -out backend.csr -subj /CN=localhost",
        "x509 -req -in backend.csr -CA ca-cert.pem -CAkey ca-key.pem -CAcreateserial"
        " -out backend-cert.pem -days 2 -extfile san.ext",
    ):
        subprocess.run(["openssl", *command.split()], cwd=certs, check=True, capture_output=True)
    return certs


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make certificates")
def test_tls_with_user_password(tmp_path: Path) -> None:
    port = free_port()
    passwords = accounts(tmp_path)
    certs = make_certs(tmp_path)
    paths = {f'"certs/{n}"': f'"{certs / n}"' for n in
             ("backend-key.pem", "backend-cert.pem", "ca-cert.pem")}  # fmt: skip
    backend_file = adapt(
        "tls-backend.json5",
        tmp_path,
        {
            "tls/192.0.2.10:7447": f"tls/127.0.0.1:{port}",
            '"magcap-users.txt"': f'"{tmp_path / "magcap-users.txt"}"',
            **paths,
        },
    )
    (tmp_path / "console").mkdir()
    console_file = adapt(
        "tls-console.json5",
        tmp_path / "console",
        {
            "tls/magcap-sim.example.org:7447": f"tls/localhost:{port}",
            "CHANGE-ME": passwords["operator"],
            '"certs/ca-cert.pem"': f'"{certs / "ca-cert.pem"}"',
        },
    )
    proc = BackendProcess(port, ["--zenoh-config", str(backend_file)], tmp_path / "tls.log")
    proc.start()
    try:
        with Client(port, "tls-pilot", config=client_config(file=console_file)) as c:
            c.wait_state(lambda s: True, READY_TIMEOUT_S)
            c.take_lease()
            assert c.jog("position", (0.0, 0.0, 0.0)).accepted
        # Plain TCP to a TLS endpoint gets nothing.
        plain = zenoh.Config.from_json5(
            f'{{mode: "peer", connect: {{endpoints: ["tcp/127.0.0.1:{port}"], timeout_ms: 1500,'
            " exit_on_failure: true}, scouting: {multicast: {enabled: false}}}"
        )
        start = time.monotonic()
        with pytest.raises(zenoh.ZError):
            zenoh.open(plain)
        assert time.monotonic() - start < 10
    finally:
        assert proc.stop() == 0, proc.log()


def test_camera_account_publishes_frames_through_the_access_control(tmp_path: Path) -> None:
    """The camera process logs in with its own file; observers see its frames, relayed."""
    port = free_port()
    passwords = accounts(tmp_path)
    passwords["camera"] = secrets.token_hex(8)
    (tmp_path / "magcap-users.txt").write_text("".join(f"{u}:{p}\n" for u, p in passwords.items()))
    for sub in ("observer", "camera"):
        (tmp_path / sub).mkdir()
    config = adapt(
        "acl-backend.json5",
        tmp_path,
        {
            "tcp/127.0.0.1:7447": f"tcp/127.0.0.1:{port}",
            '"magcap-users.txt"': f'"{tmp_path / "magcap-users.txt"}"',
        },
    )
    camera_file = adapt(
        "acl-console.json5",
        tmp_path / "camera",
        {
            "tcp/127.0.0.1:7447": f"tcp/127.0.0.1:{port}",
            'user: "observer"': 'user: "camera"',
            "CHANGE-ME": passwords["camera"],
        },
    )
    args = ["--zenoh-config", str(config), "--camera-zenoh-config", str(camera_file)]
    proc = BackendProcess(port, args, tmp_path / "acl-camera.log").start()
    try:
        observer_cfg = console_config(tmp_path, port, "observer", passwords["observer"], "observer")
        with Client(port, "watcher", config=observer_cfg) as observer:
            frames: list[proto.CameraFrame] = []
            observer.session.declare_subscriber(
                proto.KEY_CAMERA, lambda s: frames.append(proto.decode_camera_frame(s.attachment))
            )
            observer.wait_state(lambda s: True, READY_TIMEOUT_S)
            wait_for(lambda: len(frames) >= 3, "camera frames through the ACL", 60.0)
            assert frames[-1].width == 160
        assert proc.alive(), proc.log()
    finally:
        assert proc.stop() == 0, proc.log()
