#!/usr/bin/env python3
"""A rogue client of a live Skywriter run (the wire attacks of launcher/tests/it/rogue.rs).

Same user, iceoryx2's own Python binding (`iceoryx2==0.10.0`), the run's services as
docs/ipc.md describes them. It waits for the world's services, subscribes to the
estimates to follow the run's steps and, on every step, attacks:

  forge      a publisher named `agent-V` sends a plausible command for satellite V
             (--victim) for the current step, as soon as the step's estimates arrive
  values     the same publisher sends NaN, ±inf, huge and tiny values, satellite
             indices out of range and steps in the future
  estimates  tries to become a publisher of the estimates, truth and pins services
             (each admits the world's publisher alone), and notifies the end event and
             data events on the estimates event service every step
  dead       a publisher named `agent-V` sends commands for satellite V with step
             2^64 - 1 and the current step (a killed agent's commands, spoofed)

It prints one JSON line at the end: what it sent, on how many steps, and which
publisher it could not create. Exit 0 when the run ended (or --timeout), 2 on errors.
"""

import argparse
import ctypes
import json
import math
import sys
import time

import iceoryx2 as iox2

PROTOCOL_VERSION = 5
EV_DATA = 1
EV_END = 3
U64_MAX = (1 << 64) - 1


class StepHeader(ctypes.Structure):
    _fields_ = [
        ("step", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("t_send_ns", ctypes.c_uint64),
        ("n", ctypes.c_uint32),
        ("version", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyw::StepHeader"


class RelState(ctypes.Structure):
    _fields_ = [
        ("sat", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("p", ctypes.c_double * 3),
        ("v", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyw::RelState"


class TruthState(ctypes.Structure):
    _fields_ = [
        ("sat", ctypes.c_uint32),
        ("separated", ctypes.c_uint32),
        ("r", ctypes.c_double * 3),
        ("v", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyw::TruthState"


class Pin(ctypes.Structure):
    _fields_ = [
        ("sat", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("id_lo", ctypes.c_uint64),
        ("id_hi", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyw::Pin"


class CommandMsg(ctypes.Structure):
    _fields_ = [
        ("step", ctypes.c_uint64),
        ("sat", ctypes.c_uint32),
        ("averaged", ctypes.c_uint32),
        ("force", ctypes.c_double * 3),
        ("theta", ctypes.c_double),
        ("phi", ctypes.c_double),
        ("u", ctypes.c_double * 3),
        ("k", ctypes.c_double),
        ("t_world_send_ns", ctypes.c_uint64),
        ("t_agent_recv_ns", ctypes.c_uint64),
        ("t_agent_send_ns", ctypes.c_uint64),
        ("rejected_estimates", ctypes.c_uint32),
        ("rejected_heartbeats", ctypes.c_uint32),
        ("show_site", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyw::CommandMsg"


assert ctypes.sizeof(CommandMsg) == 128 and ctypes.sizeof(Pin) == 24


def command(step, sat, force=(-1e-6, 1e-7, 0.0), theta=1.0, phi=0.5, k=1e-5, u=(1e-6, 0, 0)):
    c = CommandMsg()
    c.step = step
    c.sat = sat
    c.averaged = 1
    c.force[:] = force
    c.theta = theta
    c.phi = phi
    c.u[:] = u
    c.k = k
    return c


#: The values attack: (what, function of the step and the victim → command); every one
#: comes from a publisher the run did not start, and most are also invalid.
def bad_values(step, v, n):
    nan, inf = math.nan, math.inf
    return [
        ("force NaN", command(step, v, force=(nan, 0, 0))),
        ("force +inf", command(step, v, force=(0, inf, 0))),
        ("force 1e3", command(step, v, force=(-1e3, 0, 0))),
        ("theta +inf", command(step, v, theta=inf)),
        ("theta -inf", command(step, v, theta=-inf)),
        ("phi NaN", command(step, v, phi=nan)),
        ("k 1e-300", command(step, v, k=1e-300)),
        ("k NaN", command(step, v, k=nan)),
        ("step 2^64-1", command(U64_MAX, v)),
        ("step + 1", command(step + 1, v)),
        ("step 2^63", command(1 << 63, v)),
        ("sat 9999", command(step, 9999)),
        ("sat 2^32-1", command(step, (1 << 32) - 1)),
    ]


def config(run_id):
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(run_id + "_")
    # The runs' root path (msgs::files::IOX_ROOT).
    cfg.global_cfg.root_path = iox2.Path.new("/dev/shm/iceoryx2/")
    cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
    cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    cfg.global_cfg.service.cleanup_dead_nodes_on_open = False
    return cfg


def wait_for(cfg, names, give_up_at):
    kinds = (iox2.MessagingPattern.PublishSubscribe, iox2.MessagingPattern.Event)
    while time.monotonic() < give_up_at:
        if all(iox2.Service.does_exist(nm, cfg, k, iox2.ServiceType.Ipc) for nm in names for k in kinds):
            return True
        time.sleep(0.005)
    return False


def retry(f):
    for attempt in range(100):
        try:
            return f()
        except Exception:  # transient states of a world still creating its services
            if attempt == 99:
                raise
            time.sleep(0.01)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--mode", required=True, choices=["forge", "values", "estimates", "dead"])
    ap.add_argument("--victim", type=int, default=0)
    ap.add_argument("--wait", type=float, default=120.0)
    ap.add_argument("--timeout", type=float, default=600.0)
    a = ap.parse_args()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Fatal)
    t0 = time.monotonic()
    cfg = config(a.run_id)
    svc = lambda what: iox2.ServiceName.new(f"{a.run_id}/{what}")
    if not wait_for(cfg, [svc("estimates"), svc("commands")], t0 + a.wait):
        print("rogue: the run's services did not appear", file=sys.stderr)
        return 2
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("rogue"))
        .config(cfg)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    est = retry(
        lambda: node.service_builder(svc("estimates"))
        .publish_subscribe(iox2.Slice[RelState])
        .user_header(StepHeader)
        .open()
    )
    est_ev = retry(lambda: node.service_builder(svc("estimates")).event().open())
    cmd = retry(lambda: node.service_builder(svc("commands")).publish_subscribe(CommandMsg).open())
    cmd_ev = retry(lambda: node.service_builder(svc("commands")).event().open())
    sub = est.subscriber_builder().create()
    listener = est_ev.listener_builder().create()
    notifier = cmd_ev.notifier_builder().create()
    refused, accepted = [], []
    publ = None
    if a.mode in ("forge", "values", "dead"):
        publ = cmd.publisher_builder().name(iox2.PortName.new(f"agent-{a.victim}")).create()
    est_notifier = None
    if a.mode == "estimates":
        est_notifier = est_ev.notifier_builder().create()
        for what, make in [
            ("estimates", lambda: est.publisher_builder().initial_max_slice_len(64).create()),
            (
                "truth",
                lambda: retry(
                    lambda: node.service_builder(svc("truth"))
                    .publish_subscribe(iox2.Slice[TruthState])
                    .user_header(StepHeader)
                    .open()
                )
                .publisher_builder()
                .initial_max_slice_len(64)
                .create(),
            ),
            (
                "pins",
                lambda: retry(
                    lambda: node.service_builder(svc("pins"))
                    .publish_subscribe(iox2.Slice[Pin])
                    .user_header(StepHeader)
                    .open()
                )
                .publisher_builder()
                .initial_max_slice_len(64)
                .create(),
            ),
        ]:
            try:
                p = make()
                accepted.append(what)
                p.delete()
            except Exception as e:  # what the run must make happen
                refused.append(f"{what}: {type(e).__name__}")
    print(f"rogue {a.mode}: attached", file=sys.stderr, flush=True)
    sent, steps, last = 0, 0, None
    seen_world = False
    tick = iox2.Duration.from_millis(20)
    last_new = time.monotonic()
    while time.monotonic() - t0 < a.timeout:
        # A world that has gone quiet for 5 s after its steps is gone (its end event
        # may have been missed; its files may be removed under us).
        if last is not None and time.monotonic() - last_new > 5.0:
            break
        ended = False
        try:
            ended = any(e.id.as_value == EV_END for e in listener.timed_wait(tick))
        except iox2.ListenerWaitError:
            pass
        while (s := sub.receive()) is not None:
            h = StepHeader.from_buffer_copy(s.user_header().contents)
            n = h.n
            s.delete()
            if last is not None and h.step <= last:
                continue
            last = h.step
            last_new = time.monotonic()
            steps += 1
            if a.mode == "forge":
                publ.send_copy(command(h.step, a.victim))
                sent += 1
            elif a.mode == "values":
                # Two a step, every kind in turn (the world's queue for one publisher
                # holds two: more would only overwrite each other).
                bad = bad_values(h.step, a.victim, n)
                for i in (2 * steps, 2 * steps + 1):
                    publ.send_copy(bad[i % len(bad)][1])
                    sent += 1
            elif a.mode == "dead":
                publ.send_copy(command(U64_MAX, a.victim))
                publ.send_copy(command(h.step, a.victim))
                sent += 2
            elif a.mode == "estimates":
                est_notifier.notify_with_custom_event_id(iox2.EventId.new(EV_END))
                est_notifier.notify_with_custom_event_id(iox2.EventId.new(EV_DATA))
                sent += 2
            notifier.notify()
        publishers = est.dynamic_config.number_of_publishers
        seen_world = seen_world or publishers > 0
        # The estimates attack notifies the end event itself: it ends with the world.
        if (ended and a.mode != "estimates") or (seen_world and publishers == 0):
            break
    result = {
        "mode": a.mode,
        "sent": sent,
        "steps": steps,
        "last_step": last,
        "refused": refused,
        "accepted": accepted,
        "kinds": len(bad_values(0, a.victim, 1)) if a.mode == "values" else 1,
    }
    print(json.dumps(result), flush=True)
    for x in (publ, est_notifier, notifier, listener, sub):
        if x is not None:
            x.delete()
    return 0


if __name__ == "__main__":
    sys.exit(main())
