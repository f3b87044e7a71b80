"""Probe the public entry points with bad (and borderline valid) inputs and tally what each produced.

    python tools/probe_inputs.py [--only api|cli|signals] [--json FILE]

Run it against any source tree with ``PYTHONPATH=TREE`` (e.g. an export of ``main`` for the "before"
tally). Every case says what a user should get: ``error`` (a ConfigError / one line on stderr and exit 2)
or ``ok`` (accepted, and right). Each outcome is classified as

- ``clear``      refused with a one-line message naming the field (or accepted and right, for ``ok`` cases)
- ``traceback``  any other exception / a traceback on stderr / a crash or a hang
- ``wrong``      accepted although it should be refused, or accepted with a wrong result
- ``refused``    a valid input refused (an ``ok`` case that raised a ConfigError)

API cases run in this process under an address-space limit (so a huge request fails instead of eating
the machine) and an alarm; CLI and signal cases run ``python -m fdd_ftc.cli`` in subprocesses.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

LIMIT_AS = 6 << 30  # bytes of address space for the probe and its subprocesses
TIMEOUT = 90  # s per case

API_CASES = [
    # (name, code, expect, check) -- check: an expression on `r` (the value of `code`) that must hold for "ok"
    # -- Scenario
    ("Scenario(seeds=5) (a count, as in TOML)", "Scenario(seeds=5)", "ok", "r.seeds == (0, 1, 2, 3, 4)"),
    ("Scenario(seeds=10**12)", "Scenario(seeds=10**12)", "error", None),
    ("Scenario(seeds=range(10**12))", "Scenario(seeds=range(10**12))", "error", None),
    ("Scenario(seeds=(1.5,))", "Scenario(seeds=(1.5,))", "error", None),
    ("Scenario(seeds=(1.0,))", "Scenario(seeds=(1.0,))", "error", None),
    ("Scenario(seeds=(True,))", "Scenario(seeds=(True,))", "error", None),
    ("Scenario(seeds=np.arange(3))", "Scenario(seeds=np.arange(3))", "ok", "r.seeds == (0, 1, 2)"),
    ("Scenario(seeds='012')", "Scenario(seeds='012')", "error", None),
    ("Scenario(seeds=None)", "Scenario(seeds=None)", "error", None),
    ("Scenario(faults=('bogus',))", "Scenario(faults=('bogus',))", "error", None),
    ("Scenario(faults=Fault(1, 0.5)) (not a tuple)", "Scenario(faults=Fault(1, 0.5))", "error", None),
    ("Scenario(noise=5)", "Scenario(noise=5)", "error", None),
    ("Scenario(arm={'m1': 1})", "Scenario(arm={'m1': 1})", "error", None),
    ("Scenario(reference=None)", "Scenario(reference=None)", "error", None),
    ("Scenario(x0=np.array([0, 0, 0, 0])) (ints)", "Scenario(x0=np.array([0, 0, 0, 0]))", "ok", "r.x0 == (0.0,) * 4"),
    ("Scenario(x0=float32 array)", "Scenario(x0=np.array([0.5, 0.5, 1, 1], dtype=np.float32))", "ok", "r.x0 == (0.5, 0.5, 1.0, 1.0)"),
    ("Scenario(x0=[True, 0, 0, 0])", "Scenario(x0=[True, 0, 0, 0])", "error", None),
    ("Scenario(x0=np.zeros(200000)) message short", "Scenario(x0=np.zeros(200000))", "error", None),
    ("Scenario(x0=np.zeros((2, 2)))", "Scenario(x0=np.zeros((2, 2)))", "error", None),
    ("Scenario(x0='abcd')", "Scenario(x0='abcd')", "error", None),
    ("Scenario(Te=1e-300)", "Scenario(Te=1e-300)", "error", None),
    ("Scenario(horizon=1e308, Te=1e-10)", "Scenario(horizon=1e308, Te=1e-10)", "error", None),
    ("Scenario(horizon=1e9)", "Scenario(horizon=1e9)", "error", None),
    ("Scenario(horizon=1.0005) (not a multiple of Te)", "Scenario(horizon=1.0005)", "error", None),
    ("Scenario(horizon=0.3, Te=0.1) (a multiple up to round-off)", "Scenario(horizon=0.3, Te=0.1)", "ok", "r.n_steps == 3"),
    ("Scenario(Te=True)", "Scenario(Te=True)", "error", None),
    ("Scenario(horizon='20')", "Scenario(horizon='20')", "error", None),
    ("Scenario(name='x' * 10000)", "Scenario(name='x' * 10000)", "error", None),
    ("Scenario(name='a\\nb')", "Scenario(name='a\\nb')", "error", None),
    ("Scenario(integrator=np.array(['rk4']))", "Scenario(integrator=np.array(['rk4']))", "error", None),
    ("Scenario(disturbance=np.float32(0.5))", "Scenario(disturbance=np.float32(0.5))", "ok", "r.disturbance == 0.5"),
    ("60 faults of 0.99 on one actuator (compound ρ = 1.0)",
     "Scenario(faults=tuple(Fault(1, 0.99, start=float(i)) for i in range(60)))", "error", None),
    ("two 0.9 faults on one actuator (compound 0.99)",
     "Scenario(faults=(Fault(1, 0.9), Fault(1, 0.9, start=1.0)))", "ok", "abs(r.rho(2.0)[0] - 0.99) < 1e-12"),
    ("Scenario.from_dict([1, 2])", "Scenario.from_dict([1, 2])", "error", None),
    ("Scenario.from_toml(5)", "Scenario.from_toml(5)", "error", None),
    ("Scenario.with_(seeds=5.5)", "Scenario().with_(seeds=5.5)", "error", None),
    ("Scenario.with_(horizn=5.0) (a typo)", "Scenario().with_(horizn=5.0)", "error", None),
    ("Scenario(seeds=10**400)", "Scenario(seeds=10**400)", "error", None),
    ("Scenario.from_dict(faults=[{actuator=1.0, ...}])",
     "Scenario.from_dict({'faults': [{'actuator': 1.0, 'magnitude': 0.5}]})", "error", None),
    ("Scenario.from_dict(seeds=10**12)", "Scenario.from_dict({'seeds': 10**12})", "error", None),
    ("Scenario.from_dict(arm={m1=True})", "Scenario.from_dict({'arm': {'m1': True}})", "error", None),
    ("Scenario.from_dict(reference={amplitude='ab'})", "Scenario.from_dict({'reference': {'amplitude': 'ab'}})", "error", None),
    ("Scenario.from_dict(reference={amplitude=[1, 'a']})", "Scenario.from_dict({'reference': {'amplitude': [1, 'a']}})", "error", None),
    ("Scenario.from_dict(noise={start=0} not a list)", "Scenario.from_dict({'noise': {'start': 0.0}})", "error", None),
    # -- Fault
    ("Fault(1.0, 0.5)", "Fault(1.0, 0.5)", "error", None),
    ("Fault(np.int64(1), 0.5)", "Fault(np.int64(1), 0.5)", "ok", "type(r.actuator) is int"),
    ("Fault(np.array([1, 2]), 0.5)", "Fault(np.array([1, 2]), 0.5)", "error", None),
    ("Fault(1, np.float32(0.5))", "Fault(1, np.float32(0.5))", "ok", "r.magnitude == 0.5"),
    ("Fault(1, True)", "Fault(1, True)", "error", None),
    ("Fault(1, '0.5')", "Fault(1, '0.5')", "error", None),
    ("Fault(kind=np.array(['step']))", "Fault(1, 0.5, kind=np.array(['step']))", "error", None),
    ("Fault(interval, end=np.int64(3))", "Fault(1, 0.5, start=1.0, end=np.int64(3), kind='interval')", "ok", "r.end == 3.0"),
    ("Fault(step, end=2.0)", "Fault(1, 0.5, end=2.0)", "error", None),
    # -- noise
    ("NoiseSegment(Q='1e-4')", "NoiseSegment(0.0, Q='1e-4')", "error", None),
    ("NoiseSegment(Q=True)", "NoiseSegment(0.0, Q=True)", "error", None),
    ("NoiseSegment(Q=np.float32(1e-4))", "NoiseSegment(0.0, Q=np.float32(0.25))", "ok", "r.Q == ((0.25, 0.0), (0.0, 0.25))"),
    ("NoiseSegment(start=np.int64(0))", "NoiseSegment(np.int64(0))", "ok", "r.start == 0.0"),
    ("NoiseSegment(Q=ragged)", "NoiseSegment(0.0, Q=[[1, 2], [3]])", "error", None),
    ("NoiseSegment(Q=np.zeros(10**6))", "NoiseSegment(0.0, Q=np.zeros(10**6))", "error", None),
    ("NoiseSegment(Q=complex)", "NoiseSegment(0.0, Q=[1e-4, 1j])", "error", None),
    ("NoiseSchedule([{'start': 0}])", "NoiseSchedule([{'start': 0}])", "error", None),
    ("NoiseSchedule('abc')", "NoiseSchedule('abc')", "error", None),
    ("NoiseSchedule(5)", "NoiseSchedule(5)", "error", None),
    ("NoiseSchedule([NoiseSegment(0.0)]) (a list)", "NoiseSchedule([NoiseSegment(0.0)])", "ok", "len(r.segments) == 1"),
    # -- ArmParams
    ("ArmParams(m1=True)", "ArmParams(m1=True)", "error", None),
    ("ArmParams(m1=np.float32(2))", "ArmParams(m1=np.float32(2))", "ok", "r.m1 == 2.0"),
    ("ArmParams(m1='1')", "ArmParams(m1='1')", "error", None),
    ("ArmParams(m1=np.array([1.0, 2.0]))", "ArmParams(m1=np.array([1.0, 2.0]))", "error", None),
    ("ArmParams(m1=2) stored as float", "ArmParams(m1=2)", "ok", "type(r.m1) is float"),
    # -- Reference
    ("Reference(amplitude='ab')", "Reference(amplitude='ab')", "error", None),
    ("Reference(omega=5)", "Reference(omega=5)", "error", None),
    ("Reference(amplitude=np.array([1, 2]))", "Reference(amplitude=np.array([1, 2]))", "ok", "r.amplitude == (1.0, 2.0)"),
    ("Reference(amplitude=[True, 1.0])", "Reference(amplitude=[True, 1.0])", "error", None),
    ("Reference(amplitude=[1.0, None])", "Reference(amplitude=[1.0, None])", "error", None),
    ("Reference(amplitude=np.zeros(10**6))", "Reference(amplitude=np.zeros(10**6))", "error", None),
    # -- gains
    ("NTSCGains(beta='5')", "NTSCGains(beta='5')", "error", None),
    ("NTSCGains(beta=True)", "NTSCGains(beta=True)", "error", None),
    ("NTSCGains(p=5.0, q=3.0)", "NTSCGains(p=5.0, q=3.0)", "ok", "float(r.p) == 5.0"),
    ("NTSCGains(variant=np.array(['derived']))", "NTSCGains(variant=np.array(['derived']))", "error", None),
    ("NTSCGains(beta=[1, 'a'])", "NTSCGains(beta=[1, 'a'])", "error", None),
    ("SMCGains(k=1+2j)", "SMCGains(k=1+2j)", "error", None),
    ("SMCGains(lam=None)", "SMCGains(lam=None)", "error", None),
    ("NTSCGains(beta=(3,2) table, mu=(4,2) table)", "NTSCGains(beta=np.ones((3, 2)), mu=np.ones((4, 2)))", "error", None),
]

SCENARIO_OK = (
    "horizon = 0.05\nseeds = [0, 1, 2]\n[[faults]]\nactuator = 1\nmagnitude = 0.5\nstart = 0.01\n"
    "[[noise]]\nstart = 0.0\nQ = 1e-6\nR = 1e-6\n"
)

# (name, argv (with {tmp}, {ok}, {file}, {dir} placeholders), expect, files {name: content (str or bytes)})
CLI_CASES = [
    ("reproduce --seeds 10**12", ["reproduce", "e0", "--profile", "quick", "--seeds", str(10**12), "--out", "{tmp}/o"], "error", {}),
    ("reproduce --seeds 10**30", ["reproduce", "e0", "--profile", "quick", "--seeds", str(10**30), "--out", "{tmp}/o"], "error", {}),
    ("reproduce --seed 10**20", ["reproduce", "e0", "--profile", "quick", "--seeds", "1", "--seed", str(10**20), "--out", "{tmp}/o", "--no-progress"], "ok", {}),
    ("reproduce e0 e99 (bad id after a good one)", ["reproduce", "e0", "e99", "--out", "{tmp}/o"], "error", {}),
    ("reproduce --out an existing file", ["reproduce", "e0", "--profile", "quick", "--out", "{file}"], "error", {}),
    ("reproduce --out /proc/fdd (unwritable)", ["reproduce", "e0", "--profile", "quick", "--out", "/proc/fdd-probe"], "error", {}),
    ("reproduce --out FILE/sub", ["reproduce", "e0", "--profile", "quick", "--out", "{file}/sub"], "error", {}),
    ("reproduce (no experiment)", ["reproduce"], "error", {}),
    ("no command", [], "error", {}),
    ("reproduce --seed 1.5", ["reproduce", "e0", "--seed", "1.5"], "error", {}),
    ("reproduce --jobs 0", ["reproduce", "e0", "--jobs", "0"], "error", {}),
    ("reproduce all e99", ["reproduce", "all", "e99"], "error", {}),
    ("simulate a directory", ["simulate", "{dir}", "--out", "{tmp}/x.rrd"], "error", {}),
    ("simulate a non-UTF-8 file", ["simulate", "{tmp}/latin.toml", "--out", "{tmp}/x.rrd"], "error",
     {"latin.toml": "name = 'caf\xe9'\n".encode("latin-1")}),
    ("simulate /dev/zero", ["simulate", "/dev/zero", "--out", "{tmp}/x.rrd"], "error", {}),
    ("simulate --out an existing directory", ["simulate", "{ok}", "--out", "{dir}"], "error", {}),
    ("simulate --out /proc/x.rrd", ["simulate", "{ok}", "--out", "/proc/x.rrd"], "error", {}),
    ("simulate --out x.txt", ["simulate", "{ok}", "--out", "{tmp}/x.txt"], "error", {}),
    ("simulate --seeds 10 on a 3-seed scenario", ["simulate", "{ok}", "--out", "{tmp}/x.rrd", "--seeds", "10"], "error", {}),
    ("TOML seeds = 10**12", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error", {"s.toml": "seeds = 1000000000000\n"}),
    ("TOML seeds = [1.5]", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error", {"s.toml": "seeds = [1.5]\n"}),
    ("TOML Te = 1e-300", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error", {"s.toml": "Te = 1e-300\n"}),
    ("TOML horizon = 1e9", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error", {"s.toml": "horizon = 1e9\n"}),
    ("TOML horizon = 0.0505 (not a multiple of Te)", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "horizon = 0.0505\n"}),
    ("TOML actuator = 1.0", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "horizon = 0.05\n[[faults]]\nactuator = 1.0\nmagnitude = 0.5\n"}),
    ("TOML arm.m1 = true", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error", {"s.toml": "horizon = 0.05\n[arm]\nm1 = true\n"}),
    ("TOML reference.amplitude = 'ab'", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "horizon = 0.05\n[reference]\namplitude = 'ab'\n"}),
    ("TOML 60 faults of 0.99 on actuator 1", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "horizon = 0.05\n" + "".join(f"[[faults]]\nactuator = 1\nmagnitude = 0.99\nstart = {i}.0\n" for i in range(60))}),
    ("TOML x0 with 200k entries (message length)", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "x0 = [" + ", ".join(["0.0"] * 200000) + "]\n"}),
    ("TOML nested 100000 deep", ["simulate", "{tmp}/s.toml", "--out", "{tmp}/x.rrd"], "error",
     {"s.toml": "x0 = " + "[" * 100000 + "]" * 100000 + "\n"}),
    ("TOML with a UTF-8 byte-order mark", ["simulate", "{tmp}/bom.toml", "--out", "{tmp}/x.rrd", "--no-progress"], "ok",
     {"bom.toml": b"\xef\xbb\xbf" + SCENARIO_OK.encode()}),
    ("--version", ["--version"], "ok", {}),
]


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_AS, LIMIT_AS))


def _classify_exception(exc: BaseException, expect: str) -> tuple[str, str]:
    from fdd_ftc.errors import ConfigError

    msg = str(exc)
    if isinstance(exc, ConfigError):
        one_line = "\n" not in msg and len(msg) < 400
        if expect == "ok":
            return "refused", msg
        return ("clear" if one_line else "traceback"), msg
    return "traceback", f"{type(exc).__name__}: {msg[:200]}"


def run_api() -> list[dict]:
    import numpy as np  # noqa: F401  (used by the case code)

    from fdd_ftc.control.gains import NTSCGains, SMCGains
    from fdd_ftc.params import ArmParams
    from fdd_ftc.reference import Reference
    from fdd_ftc.scenario import Fault, NoiseSchedule, NoiseSegment, Scenario

    env = dict(np=np, Scenario=Scenario, Fault=Fault, NoiseSegment=NoiseSegment, NoiseSchedule=NoiseSchedule,
               ArmParams=ArmParams, Reference=Reference, NTSCGains=NTSCGains, SMCGains=SMCGains)

    def alarm(*_):
        raise TimeoutError("hung for more than the probe's timeout")

    signal.signal(signal.SIGALRM, alarm)
    rows = []
    for name, code, expect, check in API_CASES:
        signal.alarm(TIMEOUT)
        try:
            r = eval(code, dict(env))
            if expect == "error":
                outcome, detail = "wrong", f"accepted: {str(r)[:120]}"
            elif check is None or eval(check, dict(env, r=r)):
                outcome, detail = "clear", "accepted"
            else:
                outcome, detail = "wrong", f"accepted with a wrong value: {str(r)[:120]}"
        except BaseException as exc:  # noqa: BLE001 - the probe classifies everything
            outcome, detail = _classify_exception(exc, expect)
            if outcome == "traceback":
                detail += " @ " + traceback.extract_tb(exc.__traceback__)[-1].filename.split("/")[-1]
        finally:
            signal.alarm(0)
        rows.append(dict(kind="api", name=name, expect=expect, outcome=outcome, detail=detail))
    return rows


def _cli(args, *, cwd, timeout=TIMEOUT, **kw):
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.run([sys.executable, "-m", "fdd_ftc.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout, preexec_fn=_limit, **kw)


def run_cli() -> list[dict]:
    rows = []
    for name, argv, expect, files in CLI_CASES:
        with tempfile.TemporaryDirectory() as tmp:
            tmpp = Path(tmp)
            (tmpp / "ok.toml").write_text(SCENARIO_OK)
            (tmpp / "file").write_text("not a folder\n")
            (tmpp / "dir").mkdir()
            for fname, content in files.items():
                (tmpp / fname).write_bytes(content if isinstance(content, bytes) else content.encode())
            args = [a.format(tmp=tmp, ok=tmpp / "ok.toml", file=tmpp / "file", dir=tmpp / "dir") for a in argv]
            try:
                done = _cli(args, cwd=tmp)
                err = done.stderr.strip()
                lines = err.splitlines()
                if "Traceback" in err or done.returncode < 0 or done.returncode not in (0, 2):
                    outcome = "traceback"
                elif expect == "error":
                    outcome = "clear" if done.returncode == 2 and len(lines) == 1 and len(err) < 400 else (
                        "wrong" if done.returncode == 0 else "traceback")
                else:
                    outcome = "clear" if done.returncode == 0 else ("refused" if done.returncode == 2 else "traceback")
                detail = f"exit {done.returncode}: " + (lines[-1][:200] if lines else done.stdout.strip()[:120])
            except subprocess.TimeoutExpired:
                outcome, detail = "traceback", f"hung > {TIMEOUT} s"
        rows.append(dict(kind="cli", name=name, expect=expect, outcome=outcome, detail=detail))
    return rows


def _interrupt(argv, sig, *, wait_for: str | None, delay: float, cwd, second: float | None = None,
               group: bool = False) -> tuple[str, str]:
    """Start the CLI, wait for ``wait_for`` on stderr (if given) and ``delay`` s, send ``sig`` (to the whole
    process group, as a terminal's Ctrl-C does, when ``group``)."""
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    p = subprocess.Popen([sys.executable, "-m", "fdd_ftc.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, cwd=cwd, env=env, preexec_fn=_limit, start_new_session=group)
    send = (lambda s: os.killpg(p.pid, s)) if group else p.send_signal
    if wait_for is not None:
        seen = ""
        while wait_for not in seen:
            ch = p.stderr.read(1)
            if not ch:
                break
            seen += ch
    time.sleep(delay)
    send(sig)
    if second is not None:
        time.sleep(second)
        send(sig)
    try:
        out, err = p.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL) if group else p.kill()
        return "traceback", "did not stop"
    err = err.strip()
    lines = [ln for ln in err.splitlines() if "interrupt" in ln.lower()]
    ok = p.returncode == 130 and "Traceback" not in err and len(lines) == 1
    return ("clear" if ok else "traceback"), f"exit {p.returncode}: {(err.splitlines() or [''])[-1][:160]}"


def run_signals() -> list[dict]:
    rows = []
    run = ["reproduce", "e0", "--profile", "quick", "--no-progress", "--out", "out"]
    long = ["reproduce", "e1", "--profile", "quick", "--no-progress", "--out", "out"]
    sim = ["simulate", "sc.toml", "--out", "x.rrd", "--no-progress"]
    e4 = ["reproduce", "e4", "--profile", "quick", "--jobs", "2", "--no-progress", "--out", "out"]
    cases = [
        ("SIGINT during the run", long, signal.SIGINT, "[e1] running", 1.0, None),
        ("SIGTERM during the run", long, signal.SIGTERM, "[e1] running", 1.0, None),
        ("SIGINT 0.05 s after start (imports)", run, signal.SIGINT, None, 0.05, None),
        ("SIGTERM 0.05 s after start (imports)", run, signal.SIGTERM, None, 0.05, None),
        ("SIGINT 0.4 s after start", run, signal.SIGINT, None, 0.4, None),
        ("SIGTERM 0.4 s after start", run, signal.SIGTERM, None, 0.4, None),
        ("two SIGINTs 0.05 s apart during the run", long, signal.SIGINT, "[e1] running", 1.0, 0.05),
        ("SIGINT during simulate", sim, signal.SIGINT, None, 2.5, None),
        ("SIGTERM during simulate", sim, signal.SIGTERM, None, 2.5, None),
        ("SIGINT while e4 --jobs 2 starts workers", e4, signal.SIGINT, "[e4] running", 0.3, None),
        ("SIGTERM while e4 --jobs 2 starts workers", e4, signal.SIGTERM, "[e4] running", 0.3, None),
        ("Ctrl-C (SIGINT to the process group) while e4 --jobs 2 starts workers", e4, signal.SIGINT, "[e4] running", 0.3,
         "group"),
        ("Ctrl-C (SIGINT to the process group) while e4 --jobs 2 runs", e4, signal.SIGINT, "[e4] running", 3.0, "group"),
    ]
    for name, argv, sig, wait_for, delay, second in cases:
        group = second == "group"
        with tempfile.TemporaryDirectory() as tmp:
            Path(tmp, "sc.toml").write_text(SCENARIO_OK.replace("horizon = 0.05", "horizon = 20.0"))
            outcome, detail = _interrupt(argv, sig, wait_for=wait_for, delay=delay, cwd=tmp,
                                         second=None if group else second, group=group)
        rows.append(dict(kind="signal", name=name, expect="exit 130, one line", outcome=outcome, detail=detail))
    # a stale temporary file planted as if by a killed run (a dead pid) is removed by the next run
    with tempfile.TemporaryDirectory() as tmp:
        dead = subprocess.Popen(["true"])
        dead.wait()
        rrd = Path(tmp, "out", "rrd")
        rrd.mkdir(parents=True)
        import socket

        host = socket.gethostname().split(".")[0]
        planted = [rrd / f".e0.rrd.{host}.{dead.pid}.abc.tmp", rrd / ".e0.rrd.oldstyle.tmp"]
        for p in planted:
            p.write_text("partial")
            os.utime(p, (time.time() - 7200, time.time() - 7200))
        done = _cli(run, cwd=tmp)
        left = [p.name for p in planted if p.exists()]
        rows.append(dict(kind="signal", name="stale temp files left by a killed run", expect="removed by the next run",
                         outcome="clear" if not left and done.returncode == 0 else "wrong",
                         detail=f"exit {done.returncode}; left: {left}"))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("api", "cli", "signals"))
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    rows = []
    if a.only in (None, "api"):
        _limit()
        rows += run_api()
    if a.only in (None, "cli"):
        rows += run_cli()
    if a.only in (None, "signals"):
        rows += run_signals()
    for r in rows:
        print(f"{r['kind']:6} {r['outcome']:9} {r['name']:55} {r['detail']}")
    tally = {}
    for r in rows:
        t = tally.setdefault(r["kind"], {"tried": 0, "clear": 0, "traceback": 0, "wrong": 0, "refused": 0})
        t["tried"] += 1
        t[r["outcome"]] += 1
    for kind, t in tally.items():
        print(kind, t)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
