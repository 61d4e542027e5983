#!/usr/bin/python3
"""brrdf_capture.py — drive one capture on brrdfd from Python, over the brrdf.v1 gRPC API.

The stubs are generated from proto/ by Debian's grpc_python_plugin (the build puts them in
build/proto/python; pass that folder as --stubs; the brrdf package installs them as the Python
package brrdf.v1 and this script as brrdf-capture). Debian's python3-grpcio / python3-protobuf /
python3-h5py belong to /usr/bin/python3, hence the shebang.

    /usr/bin/python3 client/python/brrdf_capture.py --stubs build/proto/python \
        --address 127.0.0.1:50151 --angles 30,60 --grid 400:720:160 --exposures-us 1000,20000,400000

It builds a FULL plan, validates and estimates it, creates and starts the session, follows it
with WatchSession (progress, ETA, notices), opens the session file with h5py while capture
writes (SWMR) and after, and prints a summary. Exit status 0 only if the session ends DONE and
the file holds every frame the estimate promised.
"""
import argparse
import os
import sys
import threading
import time


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stubs", help="folder with the generated brrdf/v1/*_pb2*.py (default: the installed "
                   "brrdf package, /usr/lib/python3/dist-packages/brrdf)")
    p.add_argument("--address", default=os.environ.get("BRRDF_SERVER", "127.0.0.1:50151"),
                   help="brrdfd's address (host:port or unix:PATH; default $BRRDF_SERVER)")
    p.add_argument("--token", default=os.environ.get("BRRDF_TOKEN", ""),
                   help="the token brrdfd asks for (default $BRRDF_TOKEN); sent as authorization: Bearer …")
    p.add_argument("--tls-ca", default=os.environ.get("BRRDF_TLS_CA", ""),
                   help="PEM root certificate: connect with TLS (default $BRRDF_TLS_CA)")
    p.add_argument("--name", default="python capture")
    p.add_argument("--material", default="spectralon")
    p.add_argument("--angles", default="30,60", help="turntable angles in degrees, comma-separated")
    p.add_argument("--grid", default="400:720:160", help="first:last:step nm for both wavelength grids")
    p.add_argument("--exposures-us", default="1000,20000,400000", help="the fixed bracket")
    p.add_argument("--reflection-check", action="store_true", help="also list the services by server reflection")
    p.add_argument("--uncalibrated", action="store_true",
                   help="measure without a calibration (brrdfd refuses a session while it has none otherwise)")
    p.add_argument("--timeout-s", type=float, default=600)
    return p.parse_args(argv)


def open_channel(grpc, address, token, tls_ca):
    """A channel to brrdfd: TLS when a root certificate is given, the token on every call."""
    if tls_ca:
        with open(tls_ca, "rb") as f:
            channel = grpc.secure_channel(address, grpc.ssl_channel_credentials(root_certificates=f.read()))
    else:
        channel = grpc.insecure_channel(address)
    if not token:
        return channel

    class Token(grpc.UnaryUnaryClientInterceptor, grpc.UnaryStreamClientInterceptor,
                grpc.StreamUnaryClientInterceptor, grpc.StreamStreamClientInterceptor):
        def _add(self, details):
            metadata = list(details.metadata or []) + [("authorization", "Bearer " + token)]
            return details._replace(metadata=metadata) if hasattr(details, "_replace") else _Details(details, metadata)

        def intercept_unary_unary(self, continuation, details, request):
            return continuation(self._add(details), request)

        intercept_unary_stream = intercept_unary_unary

        def intercept_stream_unary(self, continuation, details, requests):
            return continuation(self._add(details), requests)

        intercept_stream_stream = intercept_stream_unary

    return grpc.intercept_channel(channel, Token())


class _Details:
    """grpc.ClientCallDetails with other metadata (grpc's own is not a namedtuple everywhere)."""

    def __init__(self, details, metadata):
        self.method, self.timeout, self.metadata = details.method, details.timeout, metadata
        self.credentials = getattr(details, "credentials", None)
        self.wait_for_ready = getattr(details, "wait_for_ready", None)
        self.compression = getattr(details, "compression", None)


def main(argv):
    args = parse_args(argv)
    if args.stubs:
        sys.path.insert(0, args.stubs)
    import grpc
    import h5py
    from brrdf.v1 import plan_pb2, plan_pb2_grpc, session_pb2, session_pb2_grpc, types_pb2

    channel = open_channel(grpc, args.address, args.token, args.tls_ca)
    grpc.channel_ready_future(channel).result(timeout=30)
    plans = plan_pb2_grpc.PlansStub(channel)
    sessions = session_pb2_grpc.SessionsStub(channel)

    if args.reflection_check:
        # grpc.reflection.v1alpha ServerReflectionInfo with list_services = "" (field 7): raw bytes,
        # since Debian ships no grpc_reflection module. The answer names every service.
        call = channel.stream_stream("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                     request_serializer=lambda b: b, response_deserializer=lambda b: b)
        answer = b"".join(call(iter([b"\x3a\x00"]), timeout=10))
        for service in (b"brrdf.v1.Rig", b"brrdf.v1.Plans", b"brrdf.v1.Sessions", b"brrdf.v1.Data", b"grpc.health.v1.Health"):
            if service not in answer:
                print(f"reflection does not list {service.decode()}", file=sys.stderr)
                return 1
        print("reflection lists brrdf.v1.{Rig,Plans,Sessions,Data} and grpc.health.v1.Health")

    first, last, step = (float(x) for x in args.grid.split(":"))
    plan = plan_pb2.Plan(
        strategy=plan_pb2.Plan.FULL,
        turntable_deg=[float(a) for a in args.angles.split(",")],
        bracket=plan_pb2.Bracket(kind=plan_pb2.Bracket.FIXED,
                                 exposures_us=[float(t) for t in args.exposures_us.split(",")]),
        grid=plan_pb2.PairGrid(excitation_first_nm=first, excitation_last_nm=last, excitation_step_nm=step,
                               emission_first_nm=first, emission_last_nm=last, emission_step_nm=step),
        uncalibrated=args.uncalibrated)
    estimate = plans.ValidatePlan(plan, timeout=30)
    print(f"plan: {estimate.steps} steps, {estimate.frames} frames, {estimate.bytes / 1e6:.1f} MB, "
          f"{estimate.rig_time_s / 60:.1f} min of rig time")
    for w in estimate.warnings:
        print(f"  warning: {w}")

    session = sessions.CreateSession(session_pb2.CreateSessionRequest(name=args.name, material=args.material, plan=plan),
                                     timeout=30)
    print(f"session {session.id}: {session.file_path}")
    swmr_frames = []

    def peek_while_running():
        # A viewer reading the file while capture writes it (SWMR).
        deadline = time.time() + args.timeout_s
        while time.time() < deadline and not done.is_set():
            try:
                with h5py.File(session.file_path, "r", libver="latest", swmr=True) as f:
                    d = f["frames/pixels"]
                    d.refresh()
                    swmr_frames.append(d.shape[0])
            except OSError:
                pass
            time.sleep(0.2)

    done = threading.Event()
    peeker = threading.Thread(target=peek_while_running)
    peeker.start()
    events = sessions.WatchSession(session_pb2.SessionRequest(id=session.id), timeout=args.timeout_s)
    sessions.StartSession(session_pb2.SessionRequest(id=session.id), timeout=30)
    last_print = 0.0
    final = None
    for ev in events:
        kind = ev.WhichOneof("event")
        if kind == "progress" and time.time() - last_print > 1.0:
            p = ev.progress
            print(f"  {p.steps_done}/{p.steps_total} steps, {p.rig_time_spent_s:.0f} s rig time, ETA {p.eta_s:.0f} s")
            last_print = time.time()
        elif kind == "notice":
            print(f"  {types_pb2.Notice.Severity.Name(ev.notice.severity)} [{ev.notice.device or 'engine'}] {ev.notice.message}")
        elif kind == "snapshot":
            final = ev.snapshot
            print(f"  state {session_pb2.SessionState.Name(final.state)} {final.state_reason}")
    done.set()
    peeker.join()
    final = sessions.GetSession(session_pb2.SessionRequest(id=session.id), timeout=30)
    if final.state != session_pb2.DONE:
        print(f"session ended {session_pb2.SessionState.Name(final.state)}: {final.state_reason}", file=sys.stderr)
        return 1

    with h5py.File(final.file_path, "r", libver="latest", swmr=True) as f:
        frames = f["frames/pixels"].shape[0]
        steps = f["steps"].shape[0]
        counts = f["table/count"][...]
        print(f"file: {frames} frames ({f['frames/pixels'].dtype}, {f['frames/pixels'].shape[1]}×{f['frames/pixels'].shape[2]}), "
              f"{steps} steps, {int((counts > 0).sum())} measured bins, pairs {f['pairs'].shape[0]}")
        if frames != estimate.frames or steps != estimate.steps:
            print(f"expected {estimate.frames} frames and {estimate.steps} steps", file=sys.stderr)
            return 1
    if swmr_frames:
        print(f"read during capture (SWMR): {len(swmr_frames)} looks, frame counts {swmr_frames[0]} … {swmr_frames[-1]}")
    print(f"done: {final.progress.rig_time_spent_s:.0f} s of rig time (estimated {final.estimate.rig_time_s:.0f} s)")
    return 0


def run(argv):
    """main(), with a refused or failed call said in one line (its gRPC code and the daemon's words)."""
    try:
        return main(argv)
    except Exception as e:  # grpc.RpcError is only importable once the stubs' folder is on the path
        if hasattr(e, "code") and hasattr(e, "details"):
            print(f"brrdf_capture: {e.code().name}: {e.details()}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
