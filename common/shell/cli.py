"""`etc-cosim`: the command line. Parses arguments, runs, prints; no logic of its own."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import sys
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from etc_cosim import config
from etc_cosim.config import ConfigError, Scenario
from etc_cosim.outputs import report
from etc_cosim.outputs.store import StoreError
from etc_cosim.protocol import MONITOR, NETWORK, PLANT, ROLES, ROUTER
from etc_cosim.shell.batch import ExecutorError
from etc_cosim.shell.capacity import Bounds as _CapacityBounds
from etc_cosim.shell.options import DEFAULTS, REALTIME_PRIORITY, OptionError, Options

DESCRIPTION = """\
Run the event-triggered, fixed-time trajectory-tracking controller of Pan, Zhang, Wang and Li
(Symmetry 2024, 16(4), 426) as a networked system. The arm with its sensor and servo, the
fixed-time disturbance observer and the controller are separate processes that talk over
Eclipse Zenoh; the paper's two event triggers decide, per joint, when the sensor->controller and
controller->actuator links carry a message, and every message and byte is counted against
periodic transmission. A single-process reference run gives the same trace, bit for bit."""

capacity_defaults = _CapacityBounds()
MONITOR_ENV = "ETC_COSIM_MONITOR"   # compose's switch for the monitor profile
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
DIVERGED = 5        # exit code: the plant left its safety bounds (1-4: see docs/choices.md)

EPILOG = """\
examples:
  etc-cosim run                              the paper's scenario over Zenoh, with its report
  etc-cosim run --transport memory           the single-process reference run
  etc-cosim run --scenario scenarios/paper-no-etc.toml --json out/report.json
  etc-cosim run --set trigger.paper.rho_p=[0.01,0.01] --set run.duration_s=10
  etc-cosim sweep --loss 0,0.1 --delay-ms 0,5 --out out/sweep
  etc-cosim compare --scenario scenarios/compare.toml
  etc-cosim bounds

`etc-cosim COMMAND --help` lists the options of each command."""


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", type=Path, help="scenario TOML file (default: the paper's)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override one setting (repeatable)")
    p.add_argument("--run-id", help="run id: every key lives under etc/<run-id>/ "
                                    "(default: run.run_id of the scenario)")


def _output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", type=Path, help="write the report as JSON")
    p.add_argument("--trace", type=Path, help="write the full time series as .npz")
    p.add_argument("--quiet", action="store_true",
                   help="do not print the report table or the progress line")


def _clock_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: virtual time, deterministic, as fast as possible; "
                        "realtime: samples paced at h on the wall clock")
    p.add_argument("--no-pin", action="store_true",
                   help="do not pin the co-simulation processes to a CPU (the default)")
    p.add_argument("--pin-cpu", type=int,
                   help="pin every role to this CPU (default none: spreading the roles over "
                        "the CPUs was faster in both clocks here, see docs/performance.md)")
    p.add_argument("--rt-priority", type=int, metavar="N",
                   help="run every role (and the routers `run` starts) at SCHED_FIFO priority "
                        f"N, 0 for the ordinary policy (default {REALTIME_PRIORITY} in "
                        "realtime, 0 in lockstep; needs root or CAP_SYS_NICE, else a warning)")
    p.add_argument("--spin-us", type=float, default=DEFAULTS.spin_us, metavar="US",
                   help="realtime: the plant polls for this long before each deadline instead "
                        f"of sleeping (default {DEFAULTS.spin_us:g})")
    p.add_argument("--no-hot-link", action="store_true",
                   help="hand the link a lockstep node hears every sample (and the monitor's "
                        "subscription) to the node through a Python callback like the others, "
                        "not through a channel it reads itself")
    p.add_argument("--timeout-s", type=float, default=DEFAULTS.timeout_s,
                   help="lockstep: the longest wait for an answer before the run fails "
                        f"(default {DEFAULTS.timeout_s:g})")
    p.add_argument("--apply-at", type=float, default=DEFAULTS.apply_at, metavar="FRACTION",
                   help="realtime: the servo runs at t_k + FRACTION h at the latest "
                        f"(default {DEFAULTS.apply_at:g})")


def _net_args(p: argparse.ArgumentParser, listen_default: list[str] | None) -> None:
    p.add_argument("--mode", choices=("peer", "client"), default="peer",
                   help="zenoh session mode (default peer: direct links between roles)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh endpoint to connect to, e.g. tcp/10.0.0.1:7447 (repeatable)")
    p.add_argument("--listen", action="append", default=listen_default, metavar="ENDPOINT",
                   help="zenoh endpoint to listen on (peer default: tcp/127.0.0.1:0)")
    p.add_argument("--lowlatency", action="store_true",
                   help="zenoh's low-latency unicast transport (QoS off); all roles must agree")
    p.add_argument("--startup-timeout-s", type=float, default=DEFAULTS.startup_timeout_s,
                   help="how long to wait for the other roles to appear "
                        f"(default {DEFAULTS.startup_timeout_s:g})")
    p.add_argument("--lease-ms", type=int,
                   help="zenoh link lease: a hung peer is declared gone after this long "
                        "(zenoh's default is 10000)")
    p.add_argument("--secure", metavar="DIR",
                   help="mutual TLS with the certificates of `etc-cosim certs DIR` (implies "
                        "--mode client: every flow passes the router's access control)")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="etc-cosim", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version",
                   version=f"%(prog)s {metadata.version('etc-cosim')}")
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario end to end and print its report")
    _scenario_args(r)
    _output_args(r)
    r.add_argument("--transport", choices=("zenoh", "memory"), default="zenoh",
                   help="zenoh: a router and three processes (default); memory: the "
                        "single-process reference run")
    _clock_args(r)
    r.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="use the router(s) at these endpoints instead of starting any "
                        "(repeatable: every role gets all, and moves on when one dies)")
    r.add_argument("--routers", type=int, default=1, metavar="N",
                   help="start N linked routers for the run (default 1); with 2 or more no "
                        "router is a single point of failure")
    r.add_argument("--lowlatency", action="store_true",
                   help="zenoh's low-latency unicast transport (QoS off) on every process: "
                        "faster, but every session of the fabric must agree (docs/deployment.md)")
    r.add_argument("--lease-ms", type=int, help="zenoh link lease of every role (see the roles)")
    r.add_argument("--secure", metavar="DIR",
                   help="mutual TLS and the router's access control, certificates from DIR")
    r.add_argument("--run-timeout-s", type=float,
                   help=f"stop the run after this long (default {DEFAULTS.run_timeout_base_s:g} s "
                        f"+ {DEFAULTS.run_timeout_per_sim_s:g} x the duration x the arms)")
    r.add_argument("--arms", type=int, metavar="N",
                   help="a fleet of N arms on the scenario's [network] (fleet.arms = N): each "
                        "its own plant, observer and controller, one network component, one "
                        "virtual clock; --json and --trace get .arm<i> before their suffix "
                        "(docs/network.md)")

    ro = sub.add_parser("router", help="a zenoh router (a Python session in router mode)")
    ro.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", required=True)
    ro.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="another router to link to (repeatable)")
    ro.add_argument("--lowlatency", action="store_true",
                    help="zenoh's low-latency unicast transport (QoS off); all sessions must agree")
    ro.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="run at SCHED_FIFO priority N (default 0: the ordinary policy); "
                         "`etc-cosim run --clock realtime` gives its routers the roles' priority")
    ro.add_argument("--secure", metavar="DIR",
                    help="mutual TLS, and a default-deny access control list that allows exactly "
                         "the flows of every run")

    rc = sub.add_parser("router-config", help="write zenohd's config file for a secure router "
                                              "(TLS, mutual authentication, the access control)")
    rc.add_argument("--certs-dir", required=True,
                    help="where the router will find the certificates (as it sees them)")
    rc.add_argument("--listen", action="append", required=True, metavar="ENDPOINT")
    rc.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="another router to link to (repeatable)")
    rc.add_argument("--out", type=Path, required=True)

    ce = sub.add_parser("certs", help="create a private CA and a certificate per role")
    ce.add_argument("dir", type=Path)
    ce.add_argument("--san", action="append", default=[],
                    help="another host name or address for every certificate (repeatable)")

    sw = sub.add_parser("sweep", help="run a scenario over a grid of settings (by default "
                                      "loss x delay x seeds)")
    _scenario_args(sw)
    sw.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="an axis of the grid: any setting, with values or START:STOP:COUNT, "
                         "e.g. trigger.paper.rho_p=[0.1,0.4],[0.01,0.01] or "
                         "initial.q[0]=-0.5:0.5:21 "
                         "(repeatable; adds to the scenario's sweep.vary)")
    sw.add_argument("--loss", type=_floats, metavar="P1,P2,...",
                    help="loss probabilities on the gated links (default, without --vary: "
                         "0,0.05,0.1,0.2,0.4)")
    sw.add_argument("--delay-ms", type=_floats, metavar="D1,D2,...",
                    help="delays in ms on the gated links (default, without --vary: "
                         "0,1,2,5,10,20)")
    sw.add_argument("--seeds", type=int,
                    help="impairment seeds per grid point (default 3 without --vary, else 1)")
    sw.add_argument("--links", default="sample,command",
                    help="the gated links --loss and --delay-ms impair (default both)")
    _batch_args(sw, Path("out/sweep"))

    mc = sub.add_parser("montecarlo", help="N runs with settings drawn from distributions: the "
                                           "distribution of every figure")
    _scenario_args(mc)
    mc.add_argument("--runs", type=int, help="how many runs (default: montecarlo.runs of the "
                                             "scenario, 100)")
    mc.add_argument("--seed", type=int, help="the master seed (default: montecarlo.seed, 0)")
    mc.add_argument("--draw", action="append", default=[], metavar="KEY=DIST(ARGS)",
                    help="draw a setting per run: uniform(LOW, HIGH), normal(MEAN, STD), "
                         "integers(LOW, HIGH), choice(V1, V2, ...); e.g. "
                         "'initial.q[0]=uniform(-0.5, 0.5)' (repeatable; adds to the "
                         "scenario's montecarlo.draw)")
    _batch_args(mc, Path("out/montecarlo"))

    co = sub.add_parser("compare", help="variants of a scenario side by side: messages, "
                                        "tracking, torque, inter-event times, a Pareto figure")
    _scenario_args(co)
    co.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="an axis of variants, as for sweep: any setting, e.g. "
                         "trigger.kind=paper,dynamic,relative,periodic, or "
                         "scenario=FILE1,FILE2,... (repeatable: the variants are the product; "
                         "adds to the scenario's compare.vary)")
    co.add_argument("--settle-s", type=float, metavar="S",
                    help="worst |e_p| is taken from this time on (default: compare.settle_s of "
                         "the scenario, 10)")
    _batch_args(co, Path("out/compare"))

    fr = sub.add_parser("front", help="every trigger kind swept over its own parameters: "
                                      "messages against IAE and torque, Pareto fronts, the "
                                      "fewest messages per IAE level")
    _scenario_args(fr)
    fr.add_argument("--kinds", metavar="K1,K2,...",
                    help="the trigger kinds (default: every kind that declares a front, "
                         "plugins included, and those an --axis names)")
    fr.add_argument("--axis", action="append", default=[], metavar="KIND.AXIS=V1,V2,...",
                    help="a kind's axis with these values (or START:STOP:COUNT): one of its "
                         "declared axes, e.g. paper.rho_scale=0.5,1,2, or any of its "
                         "parameters; a kind's --axis options replace its declared axes "
                         "(repeatable)")
    fr.add_argument("--levels", type=_floats, metavar="L1,L2,...",
                    help="IAE levels [rad s] of the fewest-messages table (default: the best "
                         "IAE measured x 1.02, 1.05, 1.1, 1.25, 1.5, 2)")
    fr.add_argument("--reference", metavar="KIND",
                    help="the kind compared with each other at equal messages and at equal "
                         "IAE (default: paper)")
    fr.add_argument("--settle-s", type=float, metavar="S",
                    help="worst |e_p| is taken from this time on (default: compare.settle_s of "
                         "the scenario, 10)")
    _batch_args(fr, Path("out/front"))

    ba = sub.add_parser("baselines", help="tuned baselines as scenario files: linear laws "
                                          "matched to the fixed-time laws' stiffness, periodic "
                                          "sampling at the scenario's message budget")
    _scenario_args(ba)
    ba.add_argument("--range", type=_floats, metavar="LOW,HIGH",
                    help="the error range the linear gains are matched over (default "
                         "0.001,0.01: rad for k_p, rad/s for k_nu)")
    ba.add_argument("--out", type=Path, default=Path("out/baselines"),
                    help="where the scenario files go (default out/baselines)")

    ca = sub.add_parser("capacity", help="the largest fleet that shares the scenario's network "
                                         "within bounds, for each sampling policy")
    _scenario_args(ca)
    ca.add_argument("--policy", action="append", default=[], metavar="P1,P2,...",
                    help="policies to compare (repeatable): 'sample-rate' (periodic, every "
                         "sample), 'budget' (periodic at the paper's message budget) or a "
                         "trigger kind, e.g. paper, dynamic, relative, a plugin (default "
                         "paper,sample-rate,budget)")
    ca.add_argument("--max-error", type=float, default=capacity_defaults.max_error,
                    metavar="RAD", help="every arm's worst |e_p| after settling at most this "
                                        f"(default {capacity_defaults.max_error:g})")
    ca.add_argument("--max-p99-ms", type=float, default=capacity_defaults.max_p99_ms,
                    metavar="MS", help="every arm's and link's p99 latency at most this "
                                       f"(default {capacity_defaults.max_p99_ms:g})")
    ca.add_argument("--max-arms", type=int, default=capacity_defaults.max_arms, metavar="N",
                    help=f"the largest fleet tried (default {capacity_defaults.max_arms})")
    ca.add_argument("--settle-s", type=float, metavar="S",
                    help="|e_p| and latencies count from this time on (default: "
                         "compare.settle_s of the scenario, 10)")
    _batch_args(ca, Path("out/capacity"))

    bo = sub.add_parser("bounds", help="the paper's fixed-time settling bounds and inter-event "
                                       "bound, evaluated, next to what a run measures")
    _scenario_args(bo)
    bo.add_argument("--k-nu", type=float, metavar="K",
                    help="k_nu of Lemma 1, which the paper does not give (default: the observer "
                         "bound is shown as 14/k_nu)")
    bo.add_argument("--no-run", action="store_true",
                    help="evaluate the bounds only, without running the scenario")
    bo.add_argument("--json", type=Path, help="write the bounds and the measurements as JSON")

    pl = sub.add_parser("plot", help="the paper's figures as PNG files, from a --trace file")
    pl.add_argument("trace_file", type=Path, metavar="TRACE.npz")
    pl.add_argument("--out", type=Path, default=Path("out/figures"))

    pr = sub.add_parser("probe", help="exit 0 if a role of a run is live (container healthchecks)")
    pr.add_argument("--role", choices=ROLES, required=True)
    pr.add_argument("--run-id", required=True)
    pr.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", required=True)
    pr.add_argument("--timeout-s", type=float, default=DEFAULTS.probe_timeout_s)
    pr.add_argument("--secure", metavar="DIR", help="use the monitor's certificate from DIR")

    wr = sub.add_parser("wire-report", help="run a command and print the bytes and packets it put "
                                             "on the given interfaces")
    wr.add_argument("--iface", action="append", required=True, metavar="NAME[@NETNS]",
                    help="an interface, in a network namespace after @ (repeatable)")
    wr.add_argument("--label", default="run", help="the row label")
    wr.add_argument("cmd", nargs=argparse.REMAINDER, help="-- the command to measure")

    pg = sub.add_parser("plugins", help="the trigger policies, laws and observers a scenario can "
                                        "name: built-in and installed plugins")
    pg.add_argument("--json", action="store_true", help="print them as JSON")

    for role in ROLES:
        rp = sub.add_parser(role, help=f"run the {role} role against a zenoh fabric")
        _scenario_args(rp)
        _clock_args(rp)
        _net_args(rp, None)
        rp.add_argument("--arm", type=int, default=0, metavar="I",
                        help="which arm of the scenario's fleet this process is (default 0)")
        rp.add_argument("--monitor", action="store_true",
                        help="wait for a monitor before joining, so that it hears every message "
                             "from the first; the plant also publishes ground truth and the "
                             f"report to it (also on when {MONITOR_ENV}=1)")
        if role == PLANT:
            _output_args(rp)

    nw = sub.add_parser(NETWORK, help="the network component of a networked run (a [network] "
                                      "model, or a fleet) against a zenoh fabric")
    _scenario_args(nw)
    _clock_args(nw)
    _net_args(nw, None)

    mo = sub.add_parser(MONITOR, help="listen to a run and record it in Rerun")
    _scenario_args(mo)
    _clock_args(mo)
    _net_args(mo, None)
    _rerun_args(mo)
    _rerun_args(r)
    return p


def _batch_args(p: argparse.ArgumentParser, out: Path) -> None:
    p.add_argument("--transport", choices=("memory", "zenoh"), default="memory")
    p.add_argument("--jobs", type=_positive_int, metavar="N",
                   help="workers of the embedded Dask cluster (default: one per CPU for memory, "
                        "1 for zenoh)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help=f"run on this Dask scheduler instead (default: ${SCHEDULER_ENV} if set, "
                        "else an embedded cluster)")
    p.add_argument("--out", type=Path, default=out, help=f"output folder (default {out})")
    p.add_argument("--fresh", action="store_true",
                   help="discard the runs already stored in --out instead of reusing them")
    p.add_argument("--quiet", action="store_true", help="no progress bar or cluster line")


def _rerun_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--rerun-save", metavar="PATH", help="record to an .rrd file (headless)")
    g.add_argument("--rerun-connect", metavar="URL", help="stream to a Rerun viewer at URL")
    g.add_argument("--rerun-spawn", action="store_true", help="spawn a local Rerun viewer")
    g.add_argument("--rerun-serve", action="store_true",
                   help="serve gRPC and a web viewer for a browser")
    p.add_argument("--counts-json", metavar="PATH",
                   help="write the monitor's own per-link counts next to the nodes' counters as "
                        "JSON (on run: with a --rerun-* sink)")


def _load(args: argparse.Namespace) -> Scenario:
    overrides = list(args.overrides)
    if args.run_id:
        overrides.append(f"run.run_id={json.dumps(args.run_id)}")
    if getattr(args, "arms", None) is not None:
        if args.arms < 1:
            raise OptionError(f"--arms = {args.arms}: must be >= 1")
        overrides.append(f"fleet.arms={args.arms}")
    return config.load(args.scenario, overrides)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return _dispatch(args)
    except ConfigError as exc:
        print(f"etc-cosim: bad scenario: {exc}", file=sys.stderr)
        return 2
    except OptionError as exc:
        print(f"etc-cosim: bad option: {exc}", file=sys.stderr)
        return 2
    except (StoreError, ExecutorError) as exc:
        print(f"etc-cosim {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "router":
        return _router(args)
    if args.command == "router-config":
        return _router_config(args)
    if args.command == "certs":
        from etc_cosim.security.certs import make_all

        for path in make_all(args.dir, tuple(args.san)):
            print(path)
        return 0
    if args.command == "probe":
        return _probe(args)
    if args.command == "wire-report":
        return _wire_report(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "montecarlo":
        return _montecarlo(args)
    if args.command == "compare":
        return _compare(args)
    if args.command == "front":
        return _front(args)
    if args.command == "baselines":
        return _baselines(args)
    if args.command == "bounds":
        return _bounds(args)
    if args.command == "capacity":
        return _capacity(args)
    if args.command == "plot":
        return _plot(args)
    if args.command == "plugins":
        return _plugins(args)
    sc = _load(args)
    from etc_cosim.shell import wiring

    # a URDF that is missing or does not parse, a tool frame that does not exist, a plugin that
    # cannot be built, or a trace that cannot fit is refused here, before any process starts
    wiring.check(sc)
    if args.command in ("run", PLANT):
        wiring.check_trace_budget(sc)
    if sc.networked:
        _networked_options(args, sc)
    if args.command == "run":
        return _run(args, sc)
    return _role(args, sc)


def _networked_options(args: argparse.Namespace, sc: Scenario) -> None:
    """What a networked run (a network model, or a fleet) does not do yet: refused by name."""
    what = (f"network.model = {sc.network.model!r}" if sc.network.model != "ideal"
            else f"fleet.arms = {sc.fleet.arms}")
    if getattr(args, "clock", "lockstep") != "lockstep":
        raise OptionError(f"--clock = {args.clock!r}: a networked run ({what}) is in virtual "
                          "time only (--clock lockstep)")
    if getattr(args, "secure", None):
        raise OptionError(f"--secure: the access control has no rules for a networked run "
                          f"({what}) yet")
    for flag in ("rerun_save", "rerun_connect", "rerun_spawn", "rerun_serve", "monitor"):
        if getattr(args, flag, None):
            raise OptionError(f"--{flag.replace('_', '-')}: the monitor does not follow a "
                              f"networked run ({what}) yet")
    arm = getattr(args, "arm", 0)
    if not 0 <= arm < sc.n_arms:
        raise OptionError(f"--arm = {arm}: the fleet has arms 0..{sc.n_arms - 1}")


def _options(args: argparse.Namespace) -> Options:
    """The options record with what this command line sets."""
    return dataclasses.replace(DEFAULTS, clock=args.clock, timeout_s=args.timeout_s,
                               apply_at=args.apply_at, rt_priority=_rt_priority(args),
                               spin_us=args.spin_us, hot_link=not args.no_hot_link,
                               startup_timeout_s=getattr(args, "startup_timeout_s",
                                                         DEFAULTS.startup_timeout_s),
                               pin_cpu=_pin_cpu(args))


def _rt_priority(args: argparse.Namespace) -> int:
    if args.rt_priority is not None:
        return int(args.rt_priority)
    return REALTIME_PRIORITY if args.clock == "realtime" else 0


def _pin_cpu(args: argparse.Namespace) -> int | None:
    if args.no_pin:
        return None
    if args.pin_cpu is not None:
        return int(args.pin_cpu)
    return DEFAULTS.pin_cpu


def _router(args: argparse.Namespace) -> int:
    from etc_cosim.security.acl import access_control
    from etc_cosim.shell.realtime import schedule
    from etc_cosim.shell.roles import serve_router
    from etc_cosim.wire.transport import NetConfig

    extra = {"access_control": access_control("*", 0)} if args.secure else {}
    schedule(args.rt_priority)     # before the session: Zenoh's threads inherit it
    return serve_router(NetConfig("router", tuple(args.listen), tuple(args.connect),
                                  lowlatency=args.lowlatency, extra=extra, secure=args.secure,
                                  identity=ROUTER))


def _plugins(args: argparse.Namespace) -> int:
    from etc_cosim.registry import REGISTRIES, PluginError

    rows = []
    for kind, reg in REGISTRIES.items():
        for name in reg.names():
            try:
                o = reg.origin(name)
                rows.append({"kind": kind, "name": name, "distribution": o.distribution,
                             "version": o.version, "target": o.target, "problem": ""})
            except PluginError as exc:
                rows.append({"kind": kind, "name": name, "distribution": "", "version": "",
                             "target": "", "problem": str(exc)})
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"{'kind':9}{'name':14}{'from':24}target")
        for r in rows:
            origin = f"{r['distribution']} {r['version']}".strip()
            print(f"{r['kind']:9}{r['name']:14}{origin:24}{r['target'] or r['problem']}")
    return 1 if any(r["problem"] for r in rows) else 0


def _plot(args: argparse.Namespace) -> int:
    from etc_cosim.outputs import plots

    try:
        with np.load(args.trace_file) as data:
            trace = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        print(f"etc-cosim plot: cannot read {args.trace_file}: {exc}", file=sys.stderr)
        return 2
    for path in plots.paper_figures(trace, args.out):
        print(path)
    return 0


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return n


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") \
            from None


def _sweep(args: argparse.Namespace) -> int:
    from etc_cosim.shell import sweep

    axes = sweep.grid_axes(_scenario_path(args), _base(args), args.vary, args.loss,
                           args.delay_ms, args.seeds,
                           tuple(x.strip() for x in args.links.split(",")))
    rows, computed = _batch(args, lambda scheduler: sweep.run(
        _scenario_path(args), _base(args), axes, args.transport, args.out, _workers(args),
        scheduler, args.fresh, not args.quiet))
    failed = [r for r in rows if r["error"]]
    print(f"{len(rows)} runs ({computed} computed now, {len(rows) - computed} from "
          f"{args.out / 'runs.csv'}): {args.out / 'sweep.csv'}, {args.out / 'sweep.json'}"
          + (" and heat maps" if len([a for a in axes if a.name != sweep.SEED]) == 2 else ""))
    for r in failed[:5]:
        print(f"  failed: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def _compare(args: argparse.Namespace) -> int:
    from etc_cosim.shell import compare

    base = _base(args)
    if args.settle_s is not None:
        base.append(f"compare.settle_s={args.settle_s!r}")
    axes = compare.variant_axes(_scenario_path(args), base, args.vary)
    rows, computed = _batch(args, lambda scheduler: compare.run(
        _scenario_path(args), base, axes, args.transport, args.out, _workers(args), scheduler,
        args.fresh, not args.quiet))
    print(compare.format_tables(rows))
    print(f"{len(rows)} variants ({computed} computed now, {len(rows) - computed} from "
          f"{args.out / 'runs.csv'}): {args.out / 'compare.csv'}, {args.out / 'compare.json'}, "
          f"{args.out / 'pareto.png'}, {args.out / 'tau.png'}")
    return 1 if any(r["error"] for r in rows) else 0


def _front(args: argparse.Namespace) -> int:
    from etc_cosim.shell import front

    base = _base(args)
    if args.settle_s is not None:
        base.append(f"compare.settle_s={args.settle_s!r}")
    kinds = front.kinds_of(args.kinds.split(",") if args.kinds is not None else None, args.axis)
    names = [k.name for k in kinds]
    if args.reference is not None and args.reference not in names:
        raise ConfigError(f"--reference {args.reference}: not among the kinds of the front "
                          f"({', '.join(names)})")
    if args.levels is not None:
        bad = [v for v in args.levels if not (v > 0 and v != float("inf"))]
        if bad or not args.levels:
            raise ConfigError(f"--levels {args.levels!r}: every IAE level must be a finite "
                              "number > 0")
    result, computed = _batch(args, lambda scheduler: front.run(
        _scenario_path(args), base, kinds, args.transport, args.out, _workers(args), scheduler,
        args.fresh, not args.quiet, args.levels, args.reference))
    print(front.format_tables(result))
    points = [p for k in result["kinds"].values() for p in k["points"]]
    print(f"{len(points)} runs ({computed} computed now, {len(points) - computed} from "
          f"{args.out / 'runs.csv'}): {args.out / 'front.csv'}, {args.out / 'levels.csv'}, "
          f"{args.out / 'versus.csv'}, {args.out / 'front.json'}, {args.out / 'front.png'}, "
          f"{args.out / 'front-torque.png'}")
    return 1 if any(p["error"] for p in points) else 0


def _baselines(args: argparse.Namespace) -> int:
    from etc_cosim.shell import baselines

    lo, hi = baselines.RANGE
    if args.range is not None:
        if len(args.range) != 2:
            raise ConfigError(f"--range {args.range!r}: expected LOW,HIGH")
        lo, hi = args.range
    result = baselines.run(_scenario_path(args), _base(args), args.out, lo, hi)
    print(baselines.format_table(result, args.out))
    return 0


def _capacity(args: argparse.Namespace) -> int:
    from etc_cosim.shell import capacity

    base = _base(args)
    if args.settle_s is not None:
        base.append(f"compare.settle_s={args.settle_s!r}")
    policies = [p for text in args.policy for p in text.split(",")] or \
        list(capacity.DEFAULT_POLICIES)
    bounds = capacity.Bounds(args.max_error, args.max_p99_ms, args.max_arms)
    summary = _batch(args, lambda scheduler: capacity.run(
        _scenario_path(args), base, policies, bounds, args.transport, args.out, _workers(args),
        scheduler, args.fresh, not args.quiet))
    print(capacity.format_summary(summary))
    print(f"{summary['computed_now']} fleet runs computed now: {args.out / 'capacity.csv'}, "
          f"{args.out / 'capacity.json'}, "
          + ", ".join(str(args.out / f"capacity-{p}.png") for p in summary["policies"]))
    return 0


def _bounds(args: argparse.Namespace) -> int:
    from etc_cosim.shell import bounds

    sc = _load(args)
    result = bounds.evaluate(sc, args.k_nu, run=not args.no_run)
    print(bounds.format_table(result))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    from etc_cosim.shell import montecarlo

    rows, summary, computed = _batch(args, lambda scheduler: montecarlo.run(
        _scenario_path(args), _base(args), args.draw, args.runs, args.seed, args.transport,
        args.out, _workers(args), scheduler, args.fresh, not args.quiet))
    print(montecarlo.format_summary(summary))
    print(f"{len(rows)} runs ({computed} computed now): {args.out / 'montecarlo.csv'}, "
          f"{args.out / 'summary.json'}")
    return 1 if summary["failed"] else 0


def _scenario_path(args: argparse.Namespace) -> str | None:
    return str(args.scenario) if args.scenario else None


def _base(args: argparse.Namespace) -> list[str]:
    """The --set overrides, and the run id when one is given."""
    return list(args.overrides) + ([f"run.run_id={json.dumps(args.run_id)}"] if args.run_id
                                   else [])


def _workers(args: argparse.Namespace) -> int | None:
    return args.jobs or (None if args.transport == "memory" else 1)


def _batch(args: argparse.Namespace, go: Callable[[str | None], Any]) -> Any:
    """Run a batch command on the chosen cluster (Ctrl-C keeps what is stored)."""
    scheduler = args.scheduler or os.environ.get(SCHEDULER_ENV) or None
    try:
        return go(scheduler)
    except KeyboardInterrupt:
        print(f"\netc-cosim {args.command}: interrupted; the runs completed so far are in "
              f"{args.out / 'runs.csv'}, and the same command computes only the rest",
              file=sys.stderr)
        raise


def _wire_report(args: argparse.Namespace) -> int:
    import subprocess

    from etc_cosim.outputs import interfaces as wire

    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        print("etc-cosim wire-report: no command given (put it after --)", file=sys.stderr)
        return 2
    ifaces = [wire.Interface.parse(i) for i in args.iface]
    before = [wire.read(i) for i in ifaces]
    code = subprocess.run(cmd).returncode
    rows = [(args.label, str(i), wire.delta(b, wire.read(i)))
            for i, b in zip(ifaces, before, strict=True)]
    print(wire.format_table(rows))
    return code


def _router_config(args: argparse.Namespace) -> int:
    from etc_cosim.security.acl import access_control
    from etc_cosim.wire.transport import NetConfig, config_file

    net = NetConfig("router", tuple(args.listen), tuple(args.connect),
                    extra={"access_control": access_control("*", 0)},
                    secure=args.certs_dir, identity=ROUTER)
    args.out.write_text(json.dumps(config_file(net), indent=1) + "\n")
    print(args.out)
    return 0


def _probe(args: argparse.Namespace) -> int:
    from etc_cosim.wire.keys import Keys
    from etc_cosim.wire.transport import NetConfig, TransportError, token_present

    key = Keys(args.run_id, 0).alive(args.role)
    try:
        net = NetConfig("client", (), tuple(args.connect), secure=args.secure, identity=MONITOR)
        live = token_present(net, key, args.timeout_s)
    except TransportError as exc:
        print(f"etc-cosim probe: {exc}", file=sys.stderr)
        return 1
    print(f"{args.role} of {args.run_id}: {'live' if live else 'not live'}")
    return 0 if live else 1


def _run(args: argparse.Namespace, sc: Scenario) -> int:
    opts = _options(args)
    if sc.networked:
        return _run_networked(args, sc, opts)
    if args.transport == "memory":
        from etc_cosim.shell.reference import StalledError, run_memory

        try:
            out = run_memory(sc, progress=not args.quiet)
        except StalledError as exc:
            print(f"etc-cosim run: {exc}", file=sys.stderr)
            return 1
        write_outputs(out.report, out.trace, args)
        if out.report.get("stopped"):
            print(f"etc-cosim run: {out.report['stopped']}", file=sys.stderr)
            return DIVERGED
        return 0
    from etc_cosim.shell.launch import launch

    role_args = _role_flags(args, sc, opts, ("scenario", "overrides", "clock", "timeout_s",
                                             "apply_at", "spin_us", "no_hot_link", "lowlatency",
                                             "lease_ms", "secure"))
    plant_args = _passthrough(args, ("json", "trace", "quiet"))
    monitor_args = _passthrough(args, ("rerun_save", "rerun_connect", "rerun_spawn",
                                       "rerun_serve"))
    if monitor_args:
        monitor_args += _passthrough(args, ("counts_json",))
    timeout = args.run_timeout_s or opts.run_timeout_s(sc.run.duration_s)
    try:
        if args.routers < 1:
            raise OptionError(f"--routers = {args.routers}: must be >= 1")
        return launch(role_args, plant_args, list(args.connect), timeout, args.lowlatency,
                      monitor_args, args.secure, opts, args.routers)
    except RuntimeError as exc:   # the local router did not come up
        print(f"etc-cosim run: {exc}", file=sys.stderr)
        return 1


def arm_path(path: Path | None, arm: int, arms: int) -> Path | None:
    """Where arm `arm` of a fleet of `arms` writes `path`: report.json -> report.arm3.json
    (unchanged for one arm)."""
    if path is None or arms <= 1:
        return path
    return path.with_name(f"{path.stem}.arm{arm}{path.suffix}")


def _run_networked(args: argparse.Namespace, sc: Scenario, opts: Options) -> int:
    """A run with a network component: every arm in this process (memory), or the network
    and each arm's three roles as processes on Zenoh; one report per arm and a fleet table."""
    arms = sc.n_arms
    if args.transport == "memory":
        from etc_cosim.shell.fleet import run_fleet
        from etc_cosim.shell.reference import StalledError

        try:
            out = run_fleet(sc, progress=not args.quiet)
        except StalledError as exc:
            print(f"etc-cosim run: {exc}", file=sys.stderr)
            return 1
        reports: list[Any] = [o.report for o in out.arms]
        for a, o in enumerate(out.arms):
            _write_files(o.report, o.trace, arm_path(args.json, a, arms),
                         arm_path(args.trace, a, arms))
        code = 0
    else:
        import tempfile

        from etc_cosim.shell.launch import launch_fleet

        if args.routers < 1:
            raise OptionError(f"--routers = {args.routers}: must be >= 1")
        role_args = _role_flags(args, sc, opts, ("scenario", "overrides", "timeout_s",
                                                 "no_hot_link", "lowlatency", "lease_ms"))
        if getattr(args, "arms", None) is not None:
            role_args += ["--set", f"fleet.arms={args.arms}"]
        timeout = args.run_timeout_s or opts.run_timeout_s(sc.run.duration_s * arms)
        with tempfile.TemporaryDirectory(prefix="etc-cosim-fleet-") as tmp:
            jsons = [arm_path(args.json, a, arms) or Path(tmp) / f"report.arm{a}.json"
                     for a in range(arms)]
            plant_args = [["--quiet", "--json", str(jsons[a]),
                           *(["--trace", str(arm_path(args.trace, a, arms))] if args.trace
                             else [])] for a in range(arms)]
            try:
                code = launch_fleet(role_args, plant_args, list(args.connect), timeout,
                                    args.lowlatency, opts, args.routers)
            except RuntimeError as exc:   # the local router did not come up
                print(f"etc-cosim run: {exc}", file=sys.stderr)
                return 1
            reports = [json.loads(p.read_text()) if p.exists() else None for p in jsons]
        if any(r is None for r in reports):
            return code or 1
    if not args.quiet:
        print(report.format_table(reports[0]) if arms == 1 else report.format_fleet(reports),
              flush=True)
    stopped = [f"arm {a}: {r['stopped']}" for a, r in enumerate(reports) if r.get("stopped")]
    if stopped:
        print(f"etc-cosim run: {'; '.join(stopped)}", file=sys.stderr)
        return code or DIVERGED
    return code


def _role_flags(args: argparse.Namespace, sc: Scenario, opts: Options,
                names: tuple[str, ...]) -> list[str]:
    """Every role's flags of a run: these parsed options, the run id, the CPU and priority."""
    flags = ["-v"] if args.verbose else []
    flags += _passthrough(args, names)
    flags += ["--run-id", sc.run.run_id]
    flags += ["--no-pin"] if opts.pin_cpu is None else ["--pin-cpu", str(opts.pin_cpu)]
    return [*flags, "--rt-priority", str(opts.rt_priority)]


def _passthrough(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    """The role subcommands' flags for these parsed options."""
    out: list[str] = []
    for name in names:
        value = getattr(args, name)
        flag = "--set" if name == "overrides" else "--" + name.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            out.append(flag)
        elif isinstance(value, list):
            for v in value:
                out += [flag, str(v)]
        else:
            out += [flag, str(value)]
    return out


def _role(args: argparse.Namespace, sc: Scenario) -> int:
    from etc_cosim.shell.agreement import Disagreement
    from etc_cosim.shell.roles import serve_plant, serve_responder
    from etc_cosim.wire.transport import NetConfig, TransportError

    mode = "client" if args.secure else args.mode
    listen = args.listen or (["tcp/127.0.0.1:0"] if mode == "peer" else [])
    extra = {"transport/link/tx/lease": args.lease_ms} if args.lease_ms else {}
    net = NetConfig(mode, tuple(listen), tuple(args.connect), lowlatency=args.lowlatency,
                    extra=extra, secure=args.secure, identity=args.command)
    opts = _options(args)
    try:
        if args.command == MONITOR:
            from etc_cosim.shell.monitor_role import serve_monitor

            return serve_monitor(sc, net, opts, _sink(args), args.counts_json)
        if args.command == NETWORK:
            from etc_cosim.shell.network_role import serve_network

            return serve_network(sc, net, opts)
        monitored = args.monitor or os.environ.get(MONITOR_ENV, "0") == "1"
        if args.command != PLANT:
            return serve_responder(sc, args.command, net, opts, monitored, arm=args.arm)
        result = serve_plant(sc, net, opts, monitored=monitored, progress=not args.quiet,
                             arm=args.arm)
    except TransportError as exc:
        print(f"etc-cosim {args.command}: {exc}", file=sys.stderr)
        return 1
    except Disagreement as exc:
        print(f"etc-cosim {args.command}: {exc}", file=sys.stderr)
        return 2
    if result.report is not None:
        write_outputs(result.report, result.trace, args)
    if result.error:
        print(f"etc-cosim plant: {result.error}", file=sys.stderr)
        return DIVERGED if result.diverged else 1
    return 0


def _sink(args: argparse.Namespace) -> dict[str, Any]:
    return {"save": args.rerun_save, "connect": args.rerun_connect, "spawn": args.rerun_spawn,
            "serve": args.rerun_serve}


def write_outputs(rep: Mapping[str, Any], trace: dict[str, Any],
                  args: argparse.Namespace) -> None:
    if not args.quiet:
        print(report.format_table(rep), flush=True)
    _write_files(rep, trace, args.json, args.trace)


def _write_files(rep: Mapping[str, Any], trace: dict[str, Any], json_path: Path | None,
                 trace_path: Path | None) -> None:
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(rep, indent=2) + "\n")
    if trace_path is not None:
        trace_path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(trace_path, **trace)


if __name__ == "__main__":
    sys.exit(main())
