#!/usr/bin/python3
"""test_brrdfctl.py — brrdfctl end to end: the real binary against a real brrdf-sim + brrdfd,
all on 127.0.0.1, checked against docs/brrdfctl.md (commands, JSON shapes, exit codes, progress
output, reconnecting).

Each test class starts its own simulator (free ports, a small camera) and daemon (storage in a
temp dir) in setUpClass and stops them in its class cleanups, also when a test fails. The
simulator's GigE camera binds 127.0.0.1's GigE Vision port, so only one class runs at a time
(ctest: RESOURCE_LOCK gige).

  /usr/bin/python3 tests/client/test_brrdfctl.py [ClassName[.test_name]] [-v]

Binaries: BRRDFCTL, BRRDFD, BRRDF_SIM, BRRDF_MATERIALS_DIR (default: build/ and
simulator/materials next to this file's repo). stdlib unittest only (+ h5py, python3-h5py).
"""

import hashlib
import json
import os
import pty
import re
import select
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
import unittest

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BRRDFCTL = os.environ.get("BRRDFCTL", os.path.join(REPO, "build", "client", "brrdfctl"))
BRRDFD = os.environ.get("BRRDFD", os.path.join(REPO, "build", "daemon", "brrdfd"))
BRRDF_SIM = os.environ.get("BRRDF_SIM", os.path.join(REPO, "build", "simulator", "brrdf-sim"))
PYTHON_STUBS = os.environ.get("BRRDF_PYTHON_STUBS", os.path.join(REPO, "build", "proto", "python"))
PYTHON_CLIENT = os.path.join(REPO, "client", "python", "brrdf_capture.py")
MATERIALS_DIR = os.environ.get("BRRDF_MATERIALS_DIR", os.path.join(REPO, "simulator", "materials"))

MATERIAL = "fluorescent-yellow"
WIDTH_PX, HEIGHT_PX = 136, 102  # a small camera (tests/daemon/daemon_fixture.hpp)
# The small plan of most tests: 2 angles × 6 pairs × 2 exposures. The test daemons have no
# calibration, so the plans say they measure uncalibrated (brrdfd refuses them otherwise).
SMALL = ["--first", "20", "--last", "60", "--step", "40", "--grid", "400:720:160", "--exposures-us", "2000,30000",
         "--uncalibrated"]
# A plan of ~65 s of rig time (9 angles, 55 steps): ~9 s of wall time at --time-scale 10.
LONG = ["--first", "10", "--last", "170", "--step", "20", "--grid", "400:720:160", "--exposures-us", "2000,30000",
        "--uncalibrated"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TOKEN = "brrdf-test-token-0123456789abcdef"


def free_port():
    """A TCP port free right now on 127.0.0.1 (bound to 0, read, closed)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout_s, what, interval_s=0.05):
    until = time.monotonic() + timeout_s
    while time.monotonic() < until:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError("timed out after %.0f s waiting for %s" % (timeout_s, what))


def read_text(path):
    try:
        with open(path, "r", errors="replace") as f:
            return f.read()
    except FileNotFoundError:
        return ""


def ndjson(text):
    """The JSON objects of an NDJSON text (each line must be one)."""
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def h5_text(path):
    """Every string in an HDF5 file (datasets, compound fields, attributes), joined."""
    import h5py  # python3-h5py
    parts = []

    def add(value):
        if isinstance(value, bytes):
            parts.append(value.decode("utf-8", "replace"))
        elif isinstance(value, str):
            parts.append(value)
        elif hasattr(value, "tolist"):
            flat = value.tolist()
            stack = [flat]
            while stack:
                v = stack.pop()
                if isinstance(v, (list, tuple)):
                    stack.extend(v)
                else:
                    add(v) if isinstance(v, (bytes, str)) else None

    def visit(name, obj):
        for v in obj.attrs.values():
            add(v)
        if isinstance(obj, h5py.Dataset) and (obj.dtype.kind in "OSU" or obj.dtype.names):
            add(obj[()])

    with h5py.File(path, "r") as h5:
        h5.visititems(visit)
    return "\n".join(parts)


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == PNG_MAGIC, "%s is not a PNG" % path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def stop_process(proc, sig=signal.SIGTERM, grace_s=15):
    """Stops a process we started: sig, then SIGKILL after grace_s. Never raises."""
    if proc is None or proc.poll() is not None:
        return
    try:
        proc.send_signal(sig)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
    except OSError:
        pass


class Rig:
    """brrdf-sim (free ports, no ptys, a small camera) and brrdfd on it, in a temp dir."""

    def __init__(self, name, time_scale=200, auth=False, listen="127.0.0.1:0"):
        self.dir = tempfile.mkdtemp(prefix="brrdfctl-test-%s-" % name)
        self.time_scale = time_scale
        self.listen = listen
        self.sim = None
        self.daemon = None
        self.daemon_starts = 0
        self.address = None
        self.home = os.path.join(self.dir, "home")
        self.state_home = os.path.join(self.dir, "state")
        self.config_home = os.path.join(self.dir, "config")
        self.work = os.path.join(self.dir, "work")
        for d in (self.home, self.state_home, self.config_home, self.work):
            os.makedirs(d)
        self.auth = auth
        self.tls_ca = None

    # ---- the simulator ----
    def start_sim(self):
        sim_rig = os.path.join(self.dir, "sim-rig.toml")
        with open(sim_rig, "w") as f:
            f.write("[camera]\nwidth_px = %d\nheight_px = %d\n" % (WIDTH_PX, HEIGHT_PX))
        self.sim_log = os.path.join(self.dir, "brrdf-sim.log")
        with open(self.sim_log, "w") as log:
            self.sim = subprocess.Popen(
                [BRRDF_SIM, "--material", MATERIAL, "--materials-dir", MATERIALS_DIR, "--rig", sim_rig,
                 "--time-scale", str(self.time_scale), "--no-pty", "--any-ports", "--control-port", "0"],
                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=self.dir)

        def endpoints():
            if self.sim.poll() is not None:
                raise AssertionError("brrdf-sim exited (%s):\n%s" % (self.sim.returncode, read_text(self.sim_log)))
            text = read_text(self.sim_log)
            if "control (status, faults):" not in text:
                return None
            ports = {}
            for key, pattern in (("turntable", r"^turntable \(Modbus.*\(TCP\): 127\.0\.0\.1:(\d+)$"),
                                 ("illumination", r"^illumination filter .*\(TCP\): 127\.0\.0\.1:(\d+)$"),
                                 ("detection", r"^detection filter .*\(TCP\): 127\.0\.0\.1:(\d+)$"),
                                 ("wheel", r"^LED wheel .*\(TCP\): 127\.0\.0\.1:(\d+)$"),
                                 ("control", r"^control \(status, faults\): 127\.0\.0\.1:(\d+)$")):
                m = re.search(pattern, text, re.M)
                if not m:
                    raise AssertionError("brrdf-sim did not print the %s endpoint:\n%s" % (key, text))
                ports[key] = int(m.group(1))
            if not re.search(r"^camera \(GigE Vision\): .* at 127\.0\.0\.1$", text, re.M):
                raise AssertionError("brrdf-sim serves no camera:\n" + text)
            return ports

        self.ports = wait_for(endpoints, 30, "brrdf-sim's endpoints")

    # ---- the daemon ----
    def write_configs(self):
        p = self.ports
        with open(os.path.join(self.dir, "rig.toml"), "w") as f:
            f.write(
                "[geometry]\nfocal_px = 10000\nsensor_width_px = 1360\nsensor_height_px = 1024\n" +
                "[turntable]\nuri = \"modbus-tcp://127.0.0.1:%d?unit=1\"\nmove_timeout_s = 20\n" % p["turntable"] +
                "[illumination_filter]\nuri = \"tcp://127.0.0.1:%d\"\n" % p["illumination"] +
                "[detection_filter]\nuri = \"tcp://127.0.0.1:%d\"\n" % p["detection"] +
                "[led_wheel]\nuri = \"tcp://127.0.0.1:%d\"\nopen_slot = 1\ndark_slot = 6\nmove_timeout_s = 3\n" % p["wheel"] +
                "[[led_wheel.leds]]\nslot = 2\nnominal_nm = 380\n"
                "[camera]\nuri = \"gige://127.0.0.1\"\nframe_timeout_s = 3\n")
        listen_tls = ""
        self.tls_ca = None
        if self.auth:
            # The daemon's TCP port with TLS: a self-signed certificate for 127.0.0.1, made here.
            for name in ("daemon", "other"):
                subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1",
                                "-keyout", os.path.join(self.dir, name + "-key.pem"),
                                "-out", os.path.join(self.dir, name + "-cert.pem"),
                                "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"],
                               check=True, capture_output=True)
            self.tls_ca = os.path.join(self.dir, "daemon-cert.pem")
            listen_tls = "tls_cert = \"daemon-cert.pem\"\ntls_key = \"daemon-key.pem\"\n"
        daemon = ("[rig]\nconfig = \"rig.toml\"\n[storage]\ndir = \"sessions\"\nmin_free_mb = 1\n"
                  "[listen]\ntcp = \"127.0.0.1:0\"\n" + listen_tls + "[capture]\ntable_resolution = 16\nretries = 2\nauto_resume = true\n"
                  "[sensor]\nread_noise_dn = 2.42\nblack_level_dn = 100\nsaturation_dn = 57100\n")
        if self.auth:
            tokens = os.path.join(self.dir, "tokens.txt")
            with open(tokens, "w") as f:
                f.write("# the test's token\ntester %s\n" % TOKEN)
            os.chmod(tokens, 0o600)
            daemon += "[auth]\ntoken_file = \"tokens.txt\"\n"
        self.daemon_config = os.path.join(self.dir, "brrdfd.toml")
        with open(self.daemon_config, "w") as f:
            f.write(daemon)

    def start_daemon(self, timeout_s=90):
        self.daemon_starts += 1
        self.daemon_log = os.path.join(self.dir, "brrdfd-%d.log" % self.daemon_starts)
        self.daemon_err = os.path.join(self.dir, "brrdfd-%d.err" % self.daemon_starts)
        with open(self.daemon_log, "w") as out, open(self.daemon_err, "w") as err:
            self.daemon = subprocess.Popen([BRRDFD, "--config", self.daemon_config, "--listen", self.listen],
                                           stdout=out, stderr=err, stdin=subprocess.DEVNULL, cwd=self.dir)

        def listening():
            m = re.search(r"^brrdfd: listening on (\S+)", read_text(self.daemon_log), re.M)
            if m:
                return m.group(1)
            if self.daemon.poll() is not None:
                raise AssertionError("brrdfd exited (%s):\n%s\n%s" % (self.daemon.returncode, read_text(self.daemon_log),
                                                                      read_text(self.daemon_err)[-4000:]))
            return None

        self.address = wait_for(listening, timeout_s, "brrdfd to listen")
        return self.address

    def daemon_logs(self):
        return "--- brrdfd stdout ---\n%s\n--- brrdfd stderr (end) ---\n%s" % (
            read_text(self.daemon_log)[-3000:], read_text(self.daemon_err)[-6000:])

    def stop(self):
        stop_process(self.daemon)
        stop_process(self.sim)
        if os.environ.get("BRRDF_TEST_KEEP"):
            print("kept", self.dir, file=sys.stderr)
        else:
            shutil.rmtree(self.dir, ignore_errors=True)

    # ---- brrdfctl ----
    def env(self, server=True, **extra):
        env = {k: v for k, v in os.environ.items() if not k.startswith("BRRDF_") and not k.startswith("XDG_")}
        env.update(HOME=self.home, XDG_STATE_HOME=self.state_home, XDG_CONFIG_HOME=self.config_home,
                   USER="tester", LC_ALL="C.UTF-8")
        if server and self.address:
            env["BRRDF_SERVER"] = self.address
        if self.tls_ca:
            env["BRRDF_TLS_CA"] = self.tls_ca
        for k, v in extra.items():
            if v is None:
                env.pop(k, None)
            else:
                env[k] = v
        return env

    def ctl(self, *args, timeout=120, env=None, cwd=None):
        """Runs brrdfctl; returns the CompletedProcess (text stdout/stderr)."""
        return subprocess.run([BRRDFCTL] + [str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                              env=env if env is not None else self.env(), cwd=cwd or self.work, stdin=subprocess.DEVNULL)

    def popen(self, *args, env=None, **kw):
        return subprocess.Popen([BRRDFCTL] + [str(a) for a in args], env=env if env is not None else self.env(),
                                cwd=self.work, stdin=subprocess.DEVNULL, **kw)


class RigTestCase(unittest.TestCase):
    """A test class with its own Rig (started once for the class)."""
    TIME_SCALE = 200
    AUTH = False
    FIXED_PORT = False

    @classmethod
    def setUpClass(cls):
        for binary in (BRRDFCTL, BRRDFD, BRRDF_SIM):
            if not os.access(binary, os.X_OK):
                raise AssertionError("not built (or not executable): %s — cmake --build build --target brrdfctl brrdfd brrdf-sim" % binary)
        listen = "127.0.0.1:%d" % free_port() if cls.FIXED_PORT else "127.0.0.1:0"
        cls.rig = Rig(cls.__name__, cls.TIME_SCALE, cls.AUTH, listen)
        cls.addClassCleanup(cls.rig.stop)  # runs even when setUpClass fails below
        cls.rig.start_sim()
        cls.rig.write_configs()
        cls.rig.start_daemon()

    # ---- helpers ----
    def ctl(self, *args, **kw):
        return self.rig.ctl(*args, **kw)

    def describe(self, r):
        return "brrdfctl %s → exit %s\nstdout:\n%s\nstderr:\n%s" % (
            " ".join(r.args[1:]), r.returncode, r.stdout[-4000:], r.stderr[-4000:])

    def ok(self, *args, **kw):
        r = self.ctl(*args, **kw)
        self.assertEqual(r.returncode, 0, self.describe(r))
        return r

    def ok_json(self, *args, **kw):
        r = self.ok("--json", *args, **kw)
        try:
            return json.loads(r.stdout)
        except ValueError as e:
            self.fail("not one JSON object (%s): %s" % (e, self.describe(r)))

    def fails(self, code, *args, **kw):
        r = self.ctl(*args, **kw)
        self.assertEqual(r.returncode, code, self.describe(r))
        return r

    def assert_error_shape(self, r, exit_code):
        """stderr: 'brrdfctl: …' and '  try: …'; with --json, stdout: {"error": {code, exit_code, message, hint}}."""
        self.assertRegex(r.stderr, r"(?m)^brrdfctl: \S", self.describe(r))
        self.assertRegex(r.stderr, r"(?m)^  try: \S", self.describe(r))
        if "--json" in r.args:
            doc = json.loads(r.stdout)
            self.assertEqual(set(doc), {"error"}, r.stdout)
            e = doc["error"]
            self.assertEqual(set(e), {"code", "exit_code", "message", "hint"}, r.stdout)
            self.assertEqual(e["exit_code"], exit_code, r.stdout)
            self.assertTrue(e["code"] and e["message"], r.stdout)

    def session(self, sid):
        return self.ok_json("show", sid)

    def wait_state(self, sid, states, timeout_s=60):
        last = {}

        def reached():
            last["s"] = self.session(sid)
            return last["s"]["state"] in states

        try:
            wait_for(reached, timeout_s, "session %s to be %s" % (sid, states), interval_s=0.1)
        except AssertionError:
            self.fail("session %s is %s, not %s" % (sid, last.get("s", {}).get("state"), states))
        return last["s"]

    def follow_json(self, *capture_args):
        """capture … --follow --json: returns (session id, the NDJSON objects)."""
        r = self.ok("--json", "capture", "--sample", MATERIAL, *capture_args, "--follow", timeout=180)
        lines = ndjson(r.stdout)
        self.assertGreaterEqual(len(lines), 2, self.describe(r))
        return lines[0]["session"]["id"], lines


class TestCommands(RigTestCase):
    """Every command against a running daemon, human and JSON output, the documented errors."""
    TIME_SCALE = 500
    _done = None

    def done_session(self):
        """One PCA session run to DONE (shared by the tests that need a finished session)."""
        cls = type(self)
        if cls._done is None:
            sid, lines = self.follow_json("--plan", "pca", *SMALL, "--name", "shared pca")
            self.assertEqual(lines[-1]["session"]["state"], "DONE", lines[-1])
            cls._done = (sid, lines)
        return cls._done

    # ---- status ----
    def test_status_json(self):
        s = self.ok_json("status")
        self.assertEqual(len(s["devices"]), 5, s)
        names = [d["name"] for d in s["devices"]]
        self.assertEqual(set(names), {"turntable", "illumination_filter", "detection_filter", "led_wheel", "camera"})
        for d in s["devices"]:
            self.assertIs(d["connected"], True, d)
            self.assertEqual(d["error"], "", d)
        for field in ("turntable_deg", "turntable_moving", "turntable_homed", "illumination_nm", "detection_nm",
                      "led_wheel_slot", "lock", "running_session_id", "now"):
            self.assertIn(field, s)  # proto field names, every field printed
        self.assertEqual(s["lock"]["client_name"], "", "the lock is free: %s" % s["lock"])
        self.assertEqual(s["lock"]["lease_id"], "", "the lease is never shown to others: %s" % s["lock"])

    def test_status_human(self):
        r = self.ok("status")
        for name in ("turntable", "illumination_filter", "detection_filter", "led_wheel", "camera"):
            self.assertRegex(r.stdout, r"(?m)^%s\s+yes\b" % name, r.stdout)
        self.assertIn(self.rig.address, r.stdout)
        self.assertRegex(r.stdout, r"(?m)^lock\s+free$")
        self.assertEqual(r.stderr, "")

    def test_status_watch_json(self):
        p = self.rig.popen("--json", "status", "--watch", "--heartbeat", "0.2", stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
        try:
            lines = []
            until = time.monotonic() + 30
            while len(lines) < 3 and time.monotonic() < until:
                ready, _, _ = select.select([p.stdout], [], [], max(0.0, until - time.monotonic()))
                if not ready:
                    break
                line = p.stdout.readline()
                if not line:
                    break
                lines.append(json.loads(line))
            self.assertGreaterEqual(len(lines), 2, "status --watch --json printed %d lines; stderr: %s" % (
                len(lines), p.stderr.read() if p.poll() is not None else "(running)"))
            for s in lines:
                self.assertEqual(len(s["devices"]), 5, s)
            self.assertIsNone(p.poll(), "status --watch ended by itself")
        finally:
            p.terminate()
            p.wait(timeout=10)
            p.stdout.close()
            p.stderr.close()

    # ---- the lock and manual control ----
    def test_manual_control(self):
        lease_file = os.path.join(self.rig.state_home, "brrdf", "lease-" + re.sub(r"[^A-Za-z0-9.-]", "_", self.rig.address))
        lock = self.ok_json("--name-as", "anna-test", "lock", "--lease-s", "120")
        try:
            self.assertTrue(lock["lease_id"], lock)
            self.assertEqual(lock["lease_s"], 120, lock)
            self.assertEqual(lock["client_name"], "anna-test", lock)
            # the lease is saved under XDG_STATE_HOME, mode 0600, nowhere in the real home
            self.assertTrue(os.path.isfile(lease_file), os.listdir(self.rig.state_home))
            self.assertEqual(stat.S_IMODE(os.stat(lease_file).st_mode), 0o600)
            with open(lease_file) as f:
                self.assertEqual(f.read().strip(), lock["lease_id"])
            self.assertFalse(os.path.exists(os.path.join(self.rig.home, ".local", "state", "brrdf")))

            s = self.ok_json("status")
            self.assertEqual(s["lock"]["client_name"], "anna-test", s["lock"])
            self.assertGreater(s["lock"]["expires_in_s"], 0, s["lock"])
            self.assertIn('held by "anna-test"', self.ok("status").stdout)

            s = self.ok_json("move", "40")
            self.assertAlmostEqual(s["turntable_deg"], 40, delta=0.1)
            self.assertEqual(len(s["devices"]), 5)  # a RigStatus
            s = self.ok_json("tune", "--illumination", "480", "--detection", "560")
            self.assertAlmostEqual(s["illumination_nm"], 480, delta=0.5)
            self.assertAlmostEqual(s["detection_nm"], 560, delta=0.5)
            s = self.ok_json("led", "2")
            self.assertEqual(s["led_wheel_slot"], 2)
            s = self.ok_json("led", "1")
            self.assertEqual(s["led_wheel_slot"], 1)
            self.assertAlmostEqual(self.ok_json("status")["turntable_deg"], 40, delta=0.1)

            for name in ("f.png", "f.pgm"):
                snap = self.ok_json("snap", "--exposure-us", "2000", "-o", name)
                path = os.path.join(self.rig.work, name)
                self.assertEqual((snap["width_px"], snap["height_px"]), (WIDTH_PX, HEIGHT_PX), snap)
                self.assertEqual(snap["exposure_us"], 2000, snap)
                self.assertIs(snap["dark"], False)
                self.assertEqual(snap["file"], name)
                self.assertLessEqual(snap["min_dn"], snap["mean_dn"])
                self.assertLessEqual(snap["mean_dn"], snap["max_dn"])
                self.assertGreater(snap["max_dn"], 0)
                if name.endswith(".png"):
                    self.assertEqual(png_size(path), (snap["width_px"], snap["height_px"]))
                else:
                    with open(path, "rb") as f:
                        data = f.read()
                    header = b"P5\n%d %d\n65535\n" % (snap["width_px"], snap["height_px"])
                    self.assertTrue(data.startswith(header), data[:32])
                    self.assertEqual(len(data), len(header) + 2 * snap["width_px"] * snap["height_px"])
            dark = self.ok_json("snap", "--exposure-us", "2000", "--dark")
            self.assertIs(dark["dark"], True)
            self.assertEqual(dark["file"], "")
            human = self.ok("snap", "--exposure-us", "2000")
            self.assertIn("%d×%d frame" % (WIDTH_PX, HEIGHT_PX), human.stdout)

            # an out-of-range wavelength while holding the lock: INVALID_ARGUMENT → 2, naming the field
            r = self.fails(2, "--json", "tune", "--illumination", "100")
            self.assert_error_shape(r, 2)
            self.assertIn("illumination_nm", r.stderr)
            self.assertIn("illumination_nm", json.loads(r.stdout)["error"]["message"])
        finally:
            unlocked = self.ctl("--json", "unlock")
        self.assertEqual(unlocked.returncode, 0, self.describe(unlocked))
        self.assertEqual(json.loads(unlocked.stdout), {"released": True})
        self.assertFalse(os.path.exists(lease_file), "unlock forgets the saved lease")
        self.assertEqual(self.ok_json("status")["lock"]["client_name"], "")
        # without the lock: refused in the current state → 6, saying the lock is needed
        r = self.fails(6, "move", "30")
        self.assertRegex(r.stderr, r"(?i)lock")
        self.assert_error_shape(r, 6)
        self.assertAlmostEqual(self.ok_json("status")["turntable_deg"], 40, delta=0.1)  # it did not move
        r = self.fails(6, "--json", "unlock")
        self.assert_error_shape(r, 6)

    def test_lock_held_by_another_client(self):
        other = self.rig.env(XDG_STATE_HOME=os.path.join(self.rig.dir, "other-state"))
        r = self.ctl("--name-as", "other-person", "lock", env=other)
        self.assertEqual(r.returncode, 0, self.describe(r))
        try:
            r = self.fails(6, "--json", "--name-as", "me", "lock")  # the lock is held by someone else
            self.assert_error_shape(r, 6)
            self.assertIn("other-person", r.stderr)
        finally:
            r = self.ctl("unlock", env=other)
            self.assertEqual(r.returncode, 0, self.describe(r))

    # ---- plans ----
    def test_plan_estimate(self):
        for strategy, name in (("full", "FULL"), ("pca", "PCA_STEERED")):
            doc = self.ok_json("plan", strategy, *SMALL, "--estimate")
            self.assertEqual(set(doc), {"plan", "estimate"}, doc)
            self.assertEqual(doc["plan"]["strategy"], name)
            self.assertEqual(doc["plan"]["turntable_deg"], [20, 60])
            self.assertEqual(doc["plan"]["bracket"]["exposures_us"], [2000, 30000])
            e = doc["estimate"]
            self.assertGreater(int(e["frames"]), 0, e)
            self.assertGreater(int(e["steps"]), 0, e)
            self.assertGreater(e["rig_time_s"], 0, e)
            self.assertGreater(int(e["bytes"]), 0, e)
            if strategy == "full":  # 2 angles × 6 pairs (400/560/720 nm, emission ≥ excitation) × 2 exposures
                self.assertGreaterEqual(int(e["frames"]), 2 * 6 * 2, e)
        human = self.ok("plan", "full", *SMALL, "--estimate")
        self.assertRegex(human.stdout, r"FULL plan, angles 20,60°: \d+ steps, \d+ frames")
        # without --estimate or -o: the plan JSON on stdout
        plan = json.loads(self.ok("plan", "full", *SMALL).stdout)
        self.assertEqual(plan["strategy"], "FULL")

    def test_plan_file_then_capture(self):
        self.ok("plan", "full", *SMALL, "-o", "plan.json")
        with open(os.path.join(self.rig.work, "plan.json")) as f:
            plan = json.load(f)
        self.assertEqual(plan["strategy"], "FULL")
        self.assertEqual(plan["turntable_deg"], [20, 60])
        estimate = self.ok_json("plan", "full", *SMALL, "--estimate")["estimate"]
        sid, lines = self.follow_json("--plan", "plan.json", "--name", "from a file")
        first, last = lines[0]["session"], lines[-1]["session"]
        self.assertEqual(first["plan"]["strategy"], "FULL")
        self.assertEqual(first["name"], "from a file")
        self.assertEqual(last["state"], "DONE", last)
        self.assertEqual(int(last["progress"]["steps_done"]), int(estimate["steps"]))
        # capture without --follow: the Session, state RUNNING (or already DONE)
        s = self.ok_json("capture", "--sample", MATERIAL, "--plan", "plan.json", "--name", "no follow")
        self.assertIn(s["state"], ("RUNNING", "DONE"), s)
        self.assertEqual(s["name"], "no follow")
        self.assertEqual(self.wait_state(s["id"], ("DONE",))["state"], "DONE")
        # a missing plan file is a usage error
        r = self.fails(2, "--json", "capture", "--sample", MATERIAL, "--plan", "missing.json")
        self.assert_error_shape(r, 2)

    def test_capture_follow_json(self):
        estimate = self.ok_json("plan", "pca", *SMALL, "--estimate")["estimate"]
        sid, lines = self.done_session()
        first, last = lines[0], lines[-1]
        self.assertEqual(set(first), {"session"})
        self.assertEqual(first["session"]["state"], "RUNNING", first)
        self.assertEqual(first["session"]["plan"]["strategy"], "PCA_STEERED")
        self.assertEqual(first["session"]["material"], MATERIAL)
        self.assertEqual(set(last), {"session"})
        self.assertEqual(last["session"]["state"], "DONE", last)
        self.assertEqual(last["session"]["id"], sid)
        progress = [l["progress"] for l in lines if "progress" in l]
        self.assertGreaterEqual(len(progress), 2, lines)
        for l in lines[1:-1]:
            self.assertEqual(len(l), 1, l)
            self.assertIn(next(iter(l)), ("session", "progress", "notice", "decision"), l)
        done = [int(p["steps_done"]) for p in progress]
        self.assertEqual(done, sorted(done), "steps_done never goes back")
        self.assertEqual(int(progress[-1]["steps_total"]), int(last["session"]["progress"]["steps_total"]))
        self.assertEqual(int(last["session"]["progress"]["steps_done"]), int(last["session"]["progress"]["steps_total"]))
        self.assertGreater(int(last["session"]["progress"]["steps_total"]), 0)
        self.assertTrue(any("decision" in l for l in lines), "a PCA plan journals its decisions")
        self.assertGreater(int(estimate["frames"]), 0)

    def test_sessions_and_show(self):
        older, _ = self.done_session()
        newer, lines = self.follow_json("--plan", "full", *SMALL, "--name", "newest")
        self.assertEqual(lines[-1]["session"]["state"], "DONE")
        listed = self.ok_json("sessions")
        self.assertEqual(set(listed), {"sessions"})
        ids = [s["id"] for s in listed["sessions"]]
        self.assertIn(older, ids)
        self.assertIn(newer, ids)
        self.assertEqual(ids[0], newer, "newest first: %s" % ids)
        self.assertLess(ids.index(newer), ids.index(older), "newest first: %s" % ids)
        done = self.ok_json("sessions", "--state", "done")
        self.assertTrue(all(s["state"] == "DONE" for s in done["sessions"]), done)
        self.assertIn(newer, [s["id"] for s in done["sessions"]])
        running = self.ok_json("sessions", "--state", "running,paused")
        self.assertNotIn(newer, [s["id"] for s in running["sessions"]])
        self.fails(2, "sessions", "--state", "bogus")

        human = self.ok("sessions")
        self.assertRegex(human.stdout, r"(?m)^id\s+state")
        self.assertRegex(human.stdout, r"(?m)^%s\s+DONE" % re.escape(newer))
        self.assertIn(older, human.stdout)

        s = self.ok_json("show", newer)
        self.assertEqual(s["id"], newer)
        self.assertEqual(s["state"], "DONE")
        self.assertEqual(s["name"], "newest")
        self.assertTrue(s["file_path"], s)
        for field in ("state_reason", "progress", "estimate", "notices", "decisions", "plan"):
            self.assertIn(field, s)
        human = self.ok("show", newer)
        self.assertIn(newer, human.stdout)
        self.assertRegex(human.stdout, r"(?m)^state\s+DONE")
        # show --follow of a finished session: its state, exit 0
        r = self.ok("show", newer, "--follow")
        self.assertIn("DONE", r.stdout + r.stderr)

    # ---- files ----
    def test_fetch_render_report(self):
        sid, lines = self.done_session()
        frames = int(lines[-1]["session"]["estimate"]["frames"])
        self.assertGreater(frames, 0)
        got = self.ok_json("fetch", sid, "-o", "x.h5")
        path = os.path.join(self.rig.work, "x.h5")
        with open(path, "rb") as f:
            data = f.read()
        sha = hashlib.sha256(data).hexdigest()
        self.assertEqual(got["sha256"], sha)
        self.assertEqual(got["bytes"], len(data))
        self.assertEqual(got["resumed_from"], 0)
        self.assertEqual(got["file"], "x.h5")
        self.assertFalse(os.path.exists(path + ".part"), "the .part is renamed")
        import h5py  # python3-h5py
        with h5py.File(path, "r") as h5:
            self.assertEqual(h5["/frames/pixels"].shape[0], frames)
            self.assertEqual(tuple(h5["/frames/pixels"].shape[1:]), (HEIGHT_PX, WIDTH_PX))

        # an interrupted download: the .part is continued from its size, and checks out the same
        with open(path + ".part", "wb") as f:
            f.write(data[: len(data) // 3])
        again = self.ok_json("fetch", sid, "-o", "x.h5")
        self.assertEqual(again["resumed_from"], len(data) // 3)
        self.assertGreater(again["resumed_from"], 0)
        self.assertEqual(again["sha256"], sha)
        with open(path, "rb") as f:
            self.assertEqual(hashlib.sha256(f.read()).hexdigest(), sha)
        self.assertFalse(os.path.exists(path + ".part"))
        human = self.ok("fetch", sid, "-o", "y.h5")
        self.assertIn(sha, human.stdout)
        self.assertIn("verified", human.stdout)
        # a .part that does not belong (longer than the file): removed, exit 1
        with open(os.path.join(self.rig.work, "z.h5.part"), "wb") as f:
            f.write(data + b"x" * 4096)
        r = self.fails(1, "fetch", sid, "-o", "z.h5")
        self.assertFalse(os.path.exists(os.path.join(self.rig.work, "z.h5.part")))
        self.assertIn("z.h5.part", r.stderr)
        self.ok("fetch", sid, "-o", "z.h5")
        # a .part that is not this file's beginning: the SHA-256 does not match → 9, .part removed
        with open(os.path.join(self.rig.work, "w.h5.part"), "wb") as f:
            f.write(b"\0" * 1000)
        r = self.fails(9, "--json", "fetch", sid, "-o", "w.h5")
        self.assert_error_shape(r, 9)
        self.assertEqual(json.loads(r.stdout)["error"]["code"], "CHECKSUM")
        self.assertFalse(os.path.exists(os.path.join(self.rig.work, "w.h5.part")))
        self.assertFalse(os.path.exists(os.path.join(self.rig.work, "w.h5")))
        self.assertEqual(self.ok_json("fetch", sid, "-o", "w.h5")["sha256"], sha)

        render = self.ok_json("render", "x.h5", "-o", "s.png")
        self.assertEqual(render["file"], "s.png")
        self.assertEqual(png_size(os.path.join(self.rig.work, "s.png")), (render["width_px"], render["height_px"]))
        render = self.ok_json("render", "x.h5", "-o", "t.png", "--size", "64", "--illuminant", "a", "--beta", "40")
        self.assertEqual((render["width_px"], render["height_px"]), (64, 64))
        self.assertEqual(png_size(os.path.join(self.rig.work, "t.png")), (64, 64))

        report = self.ok_json("report", "x.h5", "-o", "rep")
        folder = os.path.join(self.rig.work, "rep")
        self.assertTrue(os.path.isfile(os.path.join(folder, "index.html")))
        self.assertTrue(os.path.isfile(os.path.join(folder, "report.json")))
        with open(os.path.join(folder, "report.json")) as f:
            on_disk = json.load(f)
        for doc in (report, on_disk):
            for field in ("folder", "index", "images", "rig_time_s", "full_plan_rig_time_s", "accuracy"):
                self.assertIn(field, doc)
            self.assertIsNotNone(doc["accuracy"], "a simulator session is compared with its material")
            self.assertEqual(doc["accuracy"]["material"], MATERIAL)
            self.assertGreater(doc["rig_time_s"], 0)
            self.assertGreater(doc["full_plan_rig_time_s"], 0)
            self.assertTrue(doc["images"])
            for image in doc["images"]:
                file = os.path.join(self.rig.work, image)  # relative paths are the caller's (-o rep)
                self.assertTrue(os.path.isfile(file), image)
                png_size(file)
        with open(os.path.join(folder, "index.html")) as f:
            html = f.read()
        for image in report["images"]:  # figures as <img>, the renderings linked full size
            self.assertIn('"%s"' % os.path.basename(image), html)
        for figure in report["vector_figures"]:
            self.assertIn('href="%s"' % os.path.basename(figure), html)

    # ---- progress output ----
    def test_progress_bar_on_a_pty(self):
        master, slave = pty.openpty()
        try:
            p = self.rig.popen("capture", "--sample", MATERIAL, "--plan", "pca", *SMALL, "--follow",
                               stdout=slave, stderr=slave)
        finally:
            os.close(slave)
        chunks = []
        until = time.monotonic() + 120
        try:
            while time.monotonic() < until:
                ready, _, _ = select.select([master], [], [], 1.0)
                if ready:
                    try:
                        data = os.read(master, 65536)
                    except OSError:  # EIO: the other side closed
                        break
                    if not data:
                        break
                    chunks.append(data)
                elif p.poll() is not None:
                    break
            code = p.wait(timeout=30)
        finally:
            stop_process(p)
            os.close(master)
        out = b"".join(chunks).decode("utf-8", "replace")
        self.assertEqual(code, 0, out)
        bars = re.findall(r"\r(?:\x1b\[K)?(\[[#.]+\][^\r\n]*)", out)
        self.assertGreaterEqual(len(bars), 2, "no bar redrawn in place:\n%r" % out)
        for bar in bars:
            self.assertRegex(bar, r"^\[[#.]{10,}\]\s+\d+%\s+\d+/\d+ steps\s+rig .* left\s+wall .*, ETA \S+", repr(bar))
        self.assertTrue(any(re.match(r"\[#+\]\s+100%", b) for b in bars), "the bar reaches 100%%: %r" % bars[-3:])
        self.assertRegex(out, r"session \S+ DONE")

    def test_progress_lines_on_pipes(self):
        r = self.ok("capture", "--sample", MATERIAL, "--plan", "pca", *SMALL, "--follow")
        both = r.stdout + r.stderr
        self.assertNotIn("\r", both)
        self.assertNotIn("\x1b[", both)
        self.assertRegex(r.stdout, r"(?m)^progress \d+%: \d+/\d+ steps")
        self.assertRegex(r.stdout, r"(?m)^session \S+ started")
        self.assertRegex(r.stdout, r"(?m)^session \S+ DONE")
        self.assertNotRegex(both, r"\[[#.]{10,}\]")
        # --no-progress on a terminal: no bar either
        master, slave = pty.openpty()
        try:
            p = self.rig.popen("--no-progress", "capture", "--sample", MATERIAL, "--plan", "pca", *SMALL, "--follow",
                               stdout=subprocess.PIPE, stderr=slave)
        finally:
            os.close(slave)
        try:
            out, _ = p.communicate(timeout=120)
            err = b""
            while select.select([master], [], [], 0.2)[0]:
                try:
                    data = os.read(master, 65536)
                except OSError:
                    break
                if not data:
                    break
                err += data
        finally:
            stop_process(p)
            os.close(master)
        self.assertEqual(p.returncode, 0, err)
        self.assertNotIn(b"\x1b[", err)
        self.assertNotRegex(err.decode("utf-8", "replace"), r"\[[#.]{10,}\]")

    # ---- errors and exit codes ----
    def test_usage_errors(self):
        for args in (["--bogus-option", "status"], ["status", "--bogus"], ["move", "abc"], ["plan", "bogus"], [],
                     ["snap"], ["move"], ["capture", "--plan", "full"]):
            r = self.ctl(*args)
            self.assertEqual(r.returncode, 2, self.describe(r))
            self.assertEqual(r.stdout, "", self.describe(r))
            self.assertTrue(r.stderr.strip(), self.describe(r))
        r = self.fails(2, "--json", "move", "abc")
        doc = json.loads(r.stdout)
        self.assertEqual(doc["error"]["exit_code"], 2)
        self.assertEqual(set(doc["error"]), {"code", "exit_code", "message", "hint"})
        # daemon-side INVALID_ARGUMENT and client-side checks of values
        r = self.fails(2, "--json", "plan", "full", "--grid", "400-720")
        self.assert_error_shape(r, 2)
        self.assertIn("--grid", r.stderr)
        r = self.fails(2, "tune")  # neither --illumination nor --detection
        self.assert_error_shape(r, 2)

    def test_usage_error_format(self):
        """docs/brrdfctl.md: errors go to stderr as 'brrdfctl: …' and '  try: …' (usage errors too)."""
        for args in (["move", "abc"], ["plan", "bogus"], ["status", "--bogus"]):
            r = self.fails(2, *args)
            self.assert_error_shape(r, 2)

    def test_daemon_down(self):
        port = free_port()
        address = "127.0.0.1:%d" % port
        for args in (["--json", "--server", address, "status"], ["--json", "--server", address, "sessions"]):
            r = self.fails(3, *args, "--timeout", "3")
            self.assert_error_shape(r, 3)
            self.assertIn("cannot reach brrdfd", r.stderr)
            self.assertIn(address, r.stderr)
            self.assertIn(address, json.loads(r.stdout)["error"]["message"])
        # the environment's server is used when there is no flag; the flag wins over it
        r = self.ctl("status", "--timeout", "3", env=self.rig.env(BRRDF_SERVER=address))
        self.assertEqual(r.returncode, 3, self.describe(r))
        self.assertIn(address, r.stderr)
        self.ok("--server", self.rig.address, "status", env=self.rig.env(BRRDF_SERVER=address))

    def test_unknown_session(self):
        for cmd in (["show"], ["pause"], ["resume"], ["cancel"], ["fetch"]):
            args = cmd + ["19700101-000000-0000"] + (["-o", "nothing.h5"] if cmd == ["fetch"] else [])
            r = self.fails(5, "--json", *args)
            self.assert_error_shape(r, 5)
            self.assertEqual(json.loads(r.stdout)["error"]["code"], "NOT_FOUND")
        self.assertFalse(os.path.exists(os.path.join(self.rig.work, "nothing.h5")))

    def test_refused_in_state(self):
        sid, _ = self.done_session()
        for cmd in ("resume", "pause"):
            r = self.fails(6, "--json", cmd, sid)
            self.assert_error_shape(r, 6)
        # the session's file is not touched
        self.assertEqual(self.session(sid)["state"], "DONE")

    def test_local_file_errors(self):
        r = self.ctl("--json", "render", "missing.h5", "-o", "a.png")
        self.assertEqual(r.returncode, 2, self.describe(r))  # a missing FILE argument is a usage error
        with open(os.path.join(self.rig.work, "junk.h5"), "wb") as f:
            f.write(b"not hdf5")
        r = self.fails(1, "--json", "render", "junk.h5", "-o", "a.png")
        self.assert_error_shape(r, 1)
        r = self.fails(1, "--json", "report", "junk.h5", "-o", "rep-junk")
        self.assert_error_shape(r, 1)
        self.ok("plan", "full", *SMALL, "-o", "p.json")
        r = self.fails(1, "--json", "plan", "full", *SMALL, "-o", "no/such/dir/p.json")  # -o in a missing folder
        self.assert_error_shape(r, 1)

    def test_config_file_and_environment(self):
        """The server from the config file ($XDG_CONFIG_HOME/brrdf/brrdfctl.toml or --config / BRRDF_CONFIG)."""
        cfg_dir = os.path.join(self.rig.config_home, "brrdf")
        os.makedirs(cfg_dir, exist_ok=True)
        default_cfg = os.path.join(cfg_dir, "brrdfctl.toml")
        with open(default_cfg, "w") as f:
            f.write('server = "%s"\nclient_name = "from-config"\n' % self.rig.address)
        try:
            env = self.rig.env(server=False)
            self.assertEqual(len(self.ctl("--json", "status", env=env).stdout.strip().splitlines()), 1)
            s = json.loads(self.ctl("--json", "status", env=env).stdout)
            self.assertEqual(len(s["devices"]), 5)
            down = "127.0.0.1:%d" % free_port()
            other = os.path.join(self.rig.dir, "other.toml")
            with open(other, "w") as f:
                f.write('server = "%s"\n' % down)
            r = self.ctl("status", "--timeout", "3", "--config", other, env=env)
            self.assertEqual(r.returncode, 3, self.describe(r))
            self.assertIn(down, r.stderr)
            r = self.ctl("status", "--timeout", "3", env=self.rig.env(server=False, BRRDF_CONFIG=other))
            self.assertEqual(r.returncode, 3, self.describe(r))
            with open(other, "w") as f:
                f.write('bogus_key = "x"\n')
            r = self.ctl("status", "--config", other, env=env)
            self.assertEqual(r.returncode, 2, self.describe(r))
        finally:
            os.remove(default_cfg)


class TestSessionControl(RigTestCase):
    """pause / resume / cancel with reasons, and what --follow exits with when a session stops."""
    TIME_SCALE = 10

    def test_pause_resume_cancel(self):
        follower = self.rig.popen("--json", "capture", "--sample", MATERIAL, "--plan", "full", *LONG, "--name", "long one",
                                  "--follow", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            first = json.loads(follower.stdout.readline())
            sid = first["session"]["id"]
            self.assertEqual(first["session"]["state"], "RUNNING")

            paused = self.ok_json("pause", sid, "--reason", "coffee break test")
            self.assertEqual(paused["state"], "PAUSED", paused)
            self.assertIn("coffee break test", paused["state_reason"])
            # a followed session that PAUSED: exit 8
            out, err = follower.communicate(timeout=60)
            self.assertEqual(follower.returncode, 8, "stdout:\n%s\nstderr:\n%s" % (out[-2000:], err[-2000:]))
            last = ndjson(out)[-1]
            self.assertEqual(last["session"]["state"], "PAUSED", last)
        finally:
            stop_process(follower)
        s = self.session(sid)
        self.assertEqual(s["state"], "PAUSED")
        self.assertIn("coffee break test", s["state_reason"])
        steps = int(s["progress"]["steps_done"])
        self.assertLess(steps, int(s["progress"]["steps_total"]), "the plan is long enough to pause in")
        self.assertIn("coffee break test", self.ok("show", sid).stdout)
        self.assertIn(sid, [x["id"] for x in self.ok_json("sessions", "--state", "paused")["sessions"]])
        r = self.fails(6, "--json", "pause", sid)  # already paused
        self.assert_error_shape(r, 6)

        resumed = self.ok_json("resume", sid)
        self.assertEqual(resumed["state"], "RUNNING", resumed)
        self.assertEqual(self.session(sid)["state"], "RUNNING")

        follower = self.rig.popen("--json", "show", sid, "--follow", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            first = json.loads(follower.stdout.readline())
            self.assertEqual(first["session"]["state"], "RUNNING", first)
            cancelled = self.ok_json("cancel", sid, "--reason", "wrong sample test")
            self.assertEqual(cancelled["state"], "CANCELLED", cancelled)
            self.assertIn("wrong sample test", cancelled["state_reason"])
            out, err = follower.communicate(timeout=60)
            self.assertEqual(follower.returncode, 7, "a followed session ended CANCELLED: exit 7\n%s\n%s" % (out[-2000:], err))
            self.assertEqual(ndjson(out)[-1]["session"]["state"], "CANCELLED")
        finally:
            stop_process(follower)
        s = self.session(sid)
        self.assertEqual(s["state"], "CANCELLED")
        self.assertIn("wrong sample test", s["state_reason"])
        self.assertGreaterEqual(int(s["progress"]["steps_done"]), steps)

        r = self.fails(6, "--json", "resume", sid)
        self.assert_error_shape(r, 6)
        r = self.fails(6, "cancel", sid)
        self.assert_error_shape(r, 6)
        r = self.fails(7, "show", sid, "--follow")  # a CANCELLED session followed: 7
        # the reasons are journalled in the session file
        self.ok("fetch", sid, "-o", "cancelled.h5")
        import h5py
        text = h5_text(os.path.join(self.rig.work, "cancelled.h5"))
        self.assertIn("coffee break test", text)
        self.assertIn("wrong sample test", text)

    def test_cancel_default_reason_and_human_output(self):
        s = self.ok_json("capture", "--sample", MATERIAL, "--plan", "full", *LONG, "--name", "to cancel")
        sid = s["id"]
        self.assertEqual(s["state"], "RUNNING")
        r = self.ok("pause", sid)  # no reason: fine
        self.assertRegex(r.stdout, r"session %s PAUSED" % re.escape(sid))
        r = self.ok("resume", sid)
        self.assertRegex(r.stdout, r"session %s RUNNING" % re.escape(sid))
        r = self.ok("--name-as", "canceller", "cancel", sid)
        self.assertRegex(r.stdout, r"session %s CANCELLED" % re.escape(sid))
        self.assertIn("canceller", self.session(sid)["state_reason"])


class TestAuth(RigTestCase):
    """A daemon with [auth] token_file and TLS on its TCP port: no token or a wrong one → 4; the
    right one from the flag, the environment or a config file → 0. The token is never printed.
    (Every call here trusts the daemon's certificate through BRRDF_TLS_CA.)"""
    TIME_SCALE = 500
    AUTH = True

    def test_python_client_with_token_and_tls(self):
        # The Python example on the same daemon: TLS root and token from its flags, or from the
        # BRRDF_* environment as brrdfctl takes them; without the token the daemon refuses it.
        args = ["/usr/bin/python3", PYTHON_CLIENT, "--stubs", PYTHON_STUBS, "--address", self.rig.address,
                "--material", "spectralon", "--angles", "30", "--grid", "400:720:320", "--exposures-us", "2000,30000", "--uncalibrated",
                "--timeout-s", "120"]
        env = self.rig.env(BRRDF_TLS_CA=None)
        r = subprocess.run(args + ["--token", TOKEN, "--tls-ca", self.rig.tls_ca], capture_output=True, text=True,
                           timeout=180, env=env, cwd=self.rig.work)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertRegex(r.stdout, r"session \S+: ")
        self.assertIn("state DONE", r.stdout)
        r = subprocess.run(args, capture_output=True, text=True, timeout=180, env=self.rig.env(BRRDF_TOKEN=TOKEN),
                           cwd=self.rig.work)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        r = subprocess.run(args + ["--tls-ca", self.rig.tls_ca], capture_output=True, text=True, timeout=180, env=env,
                           cwd=self.rig.work)
        self.assertNotEqual(r.returncode, 0, r.stdout)
        self.assertIn("UNAUTHENTICATED", r.stderr)
        self.assertNotIn(TOKEN, r.stdout + r.stderr)

    def test_tls(self):
        # Plaintext to a TLS port, or a root that did not sign the daemon's certificate: the
        # daemon cannot be reached (3), and the message names the address.
        for env in (self.rig.env(BRRDF_TLS_CA=None), self.rig.env(BRRDF_TLS_CA=os.path.join(self.rig.dir, "other-cert.pem"))):
            r = self.ctl("--token", TOKEN, "status", env=env)
            self.assertEqual(r.returncode, 3, self.describe(r))
            self.assertIn("cannot reach brrdfd at " + self.rig.address, r.stderr)
        r = self.ctl("--token", TOKEN, "--json", "status", env=self.rig.env(BRRDF_TLS_CA=None))
        self.assertEqual(json.loads(r.stdout)["error"]["exit_code"], 3)
        # The right root by flag, by environment, by config file (relative to it): connected.
        self.ok("--token", TOKEN, "--tls-ca", self.rig.tls_ca, "status", env=self.rig.env(BRRDF_TLS_CA=None))
        self.ok("--token", TOKEN, "status")
        cfg = os.path.join(self.rig.dir, "brrdfctl-tls.toml")
        with open(cfg, "w") as f:
            f.write('server = "%s"\ntls_ca = "daemon-cert.pem"\n' % self.rig.address)
        self.ok("--token", TOKEN, "--config", cfg, "status", env=self.rig.env(server=False, BRRDF_TLS_CA=None))
        r = self.ctl("--tls-ca", os.path.join(self.rig.dir, "missing.pem"), "status")
        self.assertEqual(r.returncode, 2, self.describe(r))
        self.assertIn("missing.pem does not exist", r.stderr)

    def test_no_token(self):
        for args in (["status"], ["sessions"], ["--json", "status"], ["plan", "full", *SMALL, "--estimate"]):
            r = self.fails(4, *args)
            self.assert_error_shape(r, 4)
            self.assertIn("token", r.stderr)

    def test_wrong_token(self):
        wrong = "x" * 16 + "-not-the-token"
        r = self.fails(4, "--json", "--token", wrong, "status")
        self.assert_error_shape(r, 4)
        self.assertNotIn(wrong, r.stdout + r.stderr)
        self.assertNotIn(TOKEN, r.stdout + r.stderr)
        r = self.ctl("status", env=self.rig.env(BRRDF_TOKEN=wrong))
        self.assertEqual(r.returncode, 4, self.describe(r))
        # the flag wins over the environment (both ways)
        r = self.ctl("status", "--token", wrong, env=self.rig.env(BRRDF_TOKEN=TOKEN))
        self.assertEqual(r.returncode, 4, self.describe(r))
        r = self.ctl("status", "--token", TOKEN, env=self.rig.env(BRRDF_TOKEN=wrong))
        self.assertEqual(r.returncode, 0, self.describe(r))

    def test_right_token(self):
        s = self.ok_json("--token", TOKEN, "status")
        self.assertEqual(len(s["devices"]), 5)
        r = self.ctl("--json", "status", env=self.rig.env(BRRDF_TOKEN=TOKEN))
        self.assertEqual(r.returncode, 0, self.describe(r))
        self.assertNotIn(TOKEN, r.stdout + r.stderr)
        cfg = os.path.join(self.rig.dir, "brrdfctl-auth.toml")
        with open(cfg, "w") as f:
            f.write('server = "%s"\ntoken = "%s"\n' % (self.rig.address, TOKEN))
        r = self.ctl("--json", "--config", cfg, "status", env=self.rig.env(server=False))
        self.assertEqual(r.returncode, 0, self.describe(r))
        r = self.ctl("--json", "status", env=self.rig.env(server=False, BRRDF_CONFIG=cfg))
        self.assertEqual(r.returncode, 0, self.describe(r))
        # the environment wins over the config file
        r = self.ctl("status", "--config", cfg, env=self.rig.env(server=False, BRRDF_TOKEN="y" * 20))
        self.assertEqual(r.returncode, 4, self.describe(r))
        # streams and the lock with the token
        sid, lines = self.follow_json("--token", TOKEN, "--plan", "pca", *SMALL)
        self.assertEqual(lines[-1]["session"]["state"], "DONE")
        got = self.ok_json("--token", TOKEN, "fetch", sid, "-o", "auth.h5")
        with open(os.path.join(self.rig.work, "auth.h5"), "rb") as f:
            self.assertEqual(got["sha256"], hashlib.sha256(f.read()).hexdigest())
        self.ok("--token", TOKEN, "lock")
        self.ok("--token", TOKEN, "move", "30")
        self.fails(4, "move", "35")  # the saved lease without a token
        self.ok("--token", TOKEN, "unlock")


class TestReconnect(RigTestCase):
    """capture --follow across brrdfd killed with SIGKILL and restarted on the same port: the
    session resumes on the daemon and the client reconnects and ends with it (exit 0, DONE)."""
    TIME_SCALE = 10  # the LONG plan: ~9 s of wall time, the kill comes at its first progress line
    FIXED_PORT = True

    def test_follow_survives_daemon_restart(self):
        follower = self.rig.popen("capture", "--sample", MATERIAL, "--plan", "full", *LONG, "--name", "survivor",
                                  "--follow", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stderr_lines, stdout_lines = [], []
        t_err = threading.Thread(target=lambda: stderr_lines.extend(follower.stderr), daemon=True)
        t_out = threading.Thread(target=lambda: stdout_lines.extend(follower.stdout), daemon=True)
        t_err.start()
        t_out.start()
        watcher = self.rig.popen("--json", "status", "--watch", "--heartbeat", "0.5", stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        watch_out, watch_err = [], []
        threading.Thread(target=lambda: watch_out.extend(watcher.stdout), daemon=True).start()
        threading.Thread(target=lambda: watch_err.extend(watcher.stderr), daemon=True).start()
        try:
            wait_for(lambda: any(l.startswith("progress ") for l in stdout_lines), 60, "the first progress line")
            sid = re.search(r"^session (\S+) started", "".join(stdout_lines), re.M).group(1)
            self.assertIsNone(follower.poll(), "the capture ended before the daemon was killed")
            self.rig.daemon.send_signal(signal.SIGKILL)
            self.rig.daemon.wait(timeout=10)
            time.sleep(1.0)
            self.assertIsNone(follower.poll(), "brrdfctl gave up while the daemon was down:\n" + "".join(stderr_lines))
            address = self.rig.address
            lines_before_restart = len(watch_out)
            self.assertEqual(self.rig.start_daemon(timeout_s=110), address)
            code = follower.wait(timeout=240)
            # status --watch reconnected too, and carries on printing RigStatus lines
            wait_for(lambda: len(watch_out) >= lines_before_restart + 2, 30, "status --watch lines after the restart")
            self.assertIsNone(watcher.poll(), "status --watch ended:\n" + "".join(watch_err))
            self.assertRegex("".join(watch_err), r"lost[\s\S]*reconnected")
            for line in watch_out:
                self.assertEqual(len(json.loads(line)["devices"]), 5, "status --watch --json stdout is NDJSON only")
        finally:
            stop_process(follower)
            stop_process(watcher)
        t_err.join(5)
        t_out.join(5)
        for p in (follower, watcher):
            p.stdout.close()
            p.stderr.close()
        err, out = "".join(stderr_lines), "".join(stdout_lines)
        self.assertEqual(code, 0, "stdout:\n%s\nstderr:\n%s\n%s" % (out[-3000:], err[-3000:], self.rig.daemon_logs()))
        lost = re.search(r"connection to brrdfd at %s lost" % re.escape(address), err)
        self.assertTrue(lost, err)
        back = re.search(r"reconnected", err)
        self.assertTrue(back, err)
        self.assertLess(lost.start(), back.start())
        self.assertEqual(len(re.findall(r"reconnected", err)), len(re.findall(r" lost ", err)), err)
        self.assertRegex(out, r"(?m)^session %s DONE" % re.escape(sid))
        s = self.session(sid)
        self.assertEqual(s["state"], "DONE", s)
        self.assertEqual(int(s["progress"]["steps_done"]), int(s["progress"]["steps_total"]))


if __name__ == "__main__":
    unittest.main()
