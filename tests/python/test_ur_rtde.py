"""Third-party acceptance of sadp-ursim: UR's own clients (PyPI ur-rtde 1.6.5) drive it.

The test starts the emulator binary itself and stops it afterwards. ur_rtde's
RTDEControlInterface hard-codes the controller ports (30004 RTDE, 29999 dashboard, 30003 script)
and 1.6.5's RTDEReceiveInterface takes no port either, so the emulator must run on the real
port base 29999 of 127.0.0.1; when those ports are taken the test is skipped with the reason.
"""

import math
import os
import socket
import subprocess
import time
from pathlib import Path

import pytest
from workspace_build import artifact

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")

ROOT = Path(__file__).resolve().parents[2]
PORTS = [29999, 30001, 30002, 30003, 30004, 30005]


def port_free(port):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def emulator_binary():
    override = os.environ.get("SADP_URSIM")
    if override:
        return Path(override)
    return artifact("sadp-ursim")


@pytest.fixture(scope="module")
def ursim():
    taken = [p for p in PORTS if not port_free(p)]
    if taken:
        pytest.skip(f"ur_rtde needs the real UR ports on 127.0.0.1; taken: {taken}")
    exe = emulator_binary()
    proc = subprocess.Popen(
        [str(exe), "--port-base", "29999", "--unlock-delay", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert "sadp-ursim listening" in line, line
        # Keep reading its output: an undrained pipe fills (64 KiB) and blocks the emulator's
        # logging thread mid-test.
        import threading

        threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def control_channel(cmd):
    with socket.create_connection(("127.0.0.1", 30005), timeout=5) as s:
        s.sendall((cmd + "\n").encode())
        return s.makefile().readline().strip()


def dashboard(cmd):
    with socket.create_connection(("127.0.0.1", 29999), timeout=5) as s:
        f = s.makefile("rw")
        f.readline()  # welcome
        f.write(cmd + "\n")
        f.flush()
        return f.readline().strip()


def power_up():
    assert dashboard("power on") == "Powering on"
    assert dashboard("brake release") == "Brake releasing"
    assert dashboard("robotmode") == "Robotmode: RUNNING"


def wait_until(pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.002)  # polls a live socket client for the controller's next package
    return pred()


def test_receive_interface_reads_state(ursim):
    power_up()
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    try:
        q = r.getActualQ()
        tcp = r.getActualTCPPose()
        assert len(q) == 6 and len(tcp) == 6
        assert q[1] == pytest.approx(-math.pi / 2)
        # Home pose: flange in front of the base, about 0.49 m up.
        assert tcp[2] == pytest.approx(0.4879, abs=1e-3)
        assert r.getTimestamp() > 40.0
        assert r.getRobotMode() == 7
        assert r.getSafetyMode() == 1
        t0 = r.getTimestamp()
        assert wait_until(lambda: r.getTimestamp() > t0 + 0.01)
    finally:
        r.disconnect()


def test_control_interface_movej_movel_speedl_and_servol(ursim):
    power_up()
    c = rtde_control.RTDEControlInterface("127.0.0.1")
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    try:
        assert c.isConnected() and c.isProgramRunning()
        q0 = r.getActualQ()
        goal = list(q0)
        goal[0] += 0.3
        goal[5] -= 0.2
        assert c.moveJ(goal, 1.0, 2.0)
        # The receive interface samples the controller's stream on its own thread: the state that
        # ends the move reaches it a package (2 ms) or so after moveJ returns.
        assert wait_until(lambda: r.getActualQ() == pytest.approx(goal, abs=1e-6), timeout=1.0), r.getActualQ()

        # moveL: a straight 5 cm line in z, same orientation.
        pose = r.getActualTCPPose()
        up = list(pose)
        up[2] += 0.05
        assert c.moveL(up, 0.25, 1.2)
        assert wait_until(lambda: math.dist(r.getActualTCPPose()[:3], up[:3]) < 1e-4, timeout=1.0), r.getActualTCPPose()

        # speedL: 5 cm/s up for 0.4 s, then speedStop.
        before = r.getActualTCPPose()
        assert c.speedL([0, 0, 0.05, 0, 0, 0], 0.5, 0.0)
        assert wait_until(lambda: r.getActualTCPPose()[2] > before[2] + 0.01)
        c.speedStop()
        assert wait_until(lambda: all(v == 0.0 for v in r.getActualQd()))
        after = r.getActualTCPPose()
        assert math.dist(after[:2], before[:2]) < 1e-3

        # servoL streams poses at 500 Hz; the emulator solves IK like the real script does.
        start = r.getActualTCPPose()
        target = list(start)
        for i in range(1, 251):
            t = c.initPeriod()
            target = list(start)
            target[2] = start[2] + 0.04 * i / 250
            target[1] = start[1] - 0.02 * i / 250
            assert c.servoL(target, 0.5, 0.5, 0.002, 0.1, 300)
            c.waitPeriod(t)
        # Keep holding the final target until the arm settles.
        assert wait_until(
            lambda: c.servoL(target, 0.5, 0.5, 0.002, 0.1, 300)
            and math.dist(r.getActualTCPPose()[:3], target[:3]) < 1e-3
        )
        c.servoStop()
        assert wait_until(lambda: all(v == 0.0 for v in r.getActualQd()))
        fk = c.getForwardKinematics()
        assert math.dist(fk[:3], r.getActualTCPPose()[:3]) < 1e-6
        ik = c.getInverseKinematics(r.getActualTCPPose())
        assert ik == pytest.approx(r.getActualQ(), abs=1e-6)
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()


def test_protective_stop_is_seen_by_ur_rtde(ursim):
    power_up()
    c = rtde_control.RTDEControlInterface("127.0.0.1")
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    try:
        assert control_channel("protective_stop") == "ok protective_stop"
        assert wait_until(lambda: r.isProtectiveStopped())
        assert r.getSafetyMode() == 3
        assert not c.isProgramRunning() or wait_until(lambda: not c.isProgramRunning())
        # Refused while the controller's delay runs, then accepted.
        assert wait_until(
            lambda: dashboard("unlock protective stop") == "Protective stop releasing"
        )
        assert wait_until(lambda: r.getSafetyMode() == 1)
        assert c.reuploadScript()
        assert wait_until(lambda: c.isProgramRunning())
        q = r.getActualQ()
        q[2] += 0.1
        assert c.moveJ(q, 1.0, 2.0)
    finally:
        c.stopScript()
        c.disconnect()
        r.disconnect()
