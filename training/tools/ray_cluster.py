"""The grid on a real Ray cluster (a head and worker nodes on loopback) against the local run.

    python -m training.tools.ray_cluster [--workers 2] [--cpus-per-worker 1]
        [--preset quick] [--out out/ray-cluster] [compare options] [key=value ...]

Starts a Ray head (``ray start --head --num-cpus 0``: it schedules, it runs no
task) and ``--workers`` worker nodes (``ray start --address``, ``--num-cpus``
each) on 127.0.0.1, as separate raylets like separate machines; runs
``python -m training.tools.compare --address <head>`` into
``<out>/cluster-<N>w``; runs the same grid locally without Ray into
``<out>/local`` (read back if it was made before: the grid resumes); checks that
every run's test episodes and the scripted walker's are identical; stops the
nodes it started, and only those. Prints both wall times and writes them, with
the verdict, to ``<out>/cluster-<N>w/cluster_check.json``. Exit status 1 when
the results differ.

Every node gets this checkout on its ``PYTHONPATH`` (on real machines: install
the same commit on every node, ``docs/training.md``). Unless an override sets
``vec_env``, the runs use ``vec_env=dummy``: one CPU a run, so one run per
1-CPU worker. Each node's object store is capped at ``--object-store-mb``.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from suralp_env.cli import positive_int
from training.tools._cli import fail, parser

MODULE = "training.tools.ray_cluster"
REPO = Path(__file__).resolve().parents[2]
"""The checkout every node imports (put on its ``PYTHONPATH``)."""


def _ray_cli() -> str | None:
    """The ``ray`` command of this interpreter's installation (or on PATH), or None."""
    beside = Path(sys.executable).with_name("ray")
    return str(beside) if beside.is_file() else shutil.which("ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node_env(auth: dict[str, str]) -> dict[str, str]:
    """The environment of the nodes and the drivers: this checkout first, the cluster's token."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    env.setdefault("MUJOCO_GL", "egl")
    env.update(auth)
    return env


class LoopbackCluster:
    """A Ray head and worker nodes on 127.0.0.1, each a ``ray start --block`` process.

    Used as a context manager: the nodes are up (every worker registered) inside
    it, and stopped on exit by signalling the processes it started (``ray start
    --block`` stops its node's processes when it ends): never ``ray stop``, which
    would stop every Ray on the machine.

    Token authentication (on by default for local clusters since Ray 2.59) uses a
    token made for this cluster alone (`auth_env`: ``RAY_AUTH_MODE=token`` and
    ``RAY_AUTH_TOKEN``), given to every node and to every driver (`env`), so no
    token file of the machine is read or written.

    Args:
        workers: worker nodes.
        cpus_per_worker: ``--num-cpus`` of each worker node (the head has 0).
        object_store_mb: each node's object store, MB.
        log_dir: where the nodes' output goes.
    """

    def __init__(
        self, workers: int, cpus_per_worker: int, object_store_mb: int, log_dir: Path
    ) -> None:
        if workers < 1 or cpus_per_worker < 1 or object_store_mb < 80:
            raise ValueError("need >= 1 worker, >= 1 CPU each and >= 80 MB object store")
        self.workers, self.cpus, self.store_mb = workers, cpus_per_worker, object_store_mb
        self.log_dir = log_dir
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.auth_env = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
        self._procs: list[subprocess.Popen] = []

    @property
    def pids(self) -> list[int]:
        """Process ids of the ``ray start --block`` processes, head first."""
        return [p.pid for p in self._procs]

    @property
    def temp_dir(self) -> str:
        """The head's ``--temp-dir`` (every node's session files); removed after a clean stop."""
        return self._temp

    @property
    def env(self) -> dict[str, str]:
        """The environment a driver of this cluster runs in (the nodes run in it too)."""
        return _node_env(self.auth_env)

    def _start(self, name: str, args: list[str], slot: int | None = None) -> None:
        ray = _ray_cli()
        if ray is None:
            raise RuntimeError("the ray command is not installed (pip install 'ray[default]')")
        log = open(self.log_dir / f"{name}.log", "w")  # noqa: SIM115 - lives with the node
        common = ["--block", "--disable-usage-stats"]
        common += ["--object-store-memory", str(self.store_mb * 1024 * 1024)]
        proc = subprocess.Popen(
            [ray, "start", *args, *common],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env,
            start_new_session=True,  # its own process group: stopped as one
        )
        log.close()
        if slot is None:
            self._procs.append(proc)
        else:
            self._procs[slot] = proc

    def __enter__(self) -> LoopbackCluster:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._temp = tempfile.mkdtemp(prefix="rc", dir="/tmp")  # short: socket path limit
        try:
            head = ["--head", "--port", str(self.port), "--num-cpus", "0"]
            self._start("head", [*head, "--include-dashboard=false", "--temp-dir", self._temp])
            self._wait_for_port(60.0)
            for i in range(self.workers):
                self._start(f"worker{i}", self._worker_args())
            self._wait_for_workers(120.0)
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        if exc[0] is None:  # the nodes' logs are kept when something failed
            shutil.rmtree(self._temp, ignore_errors=True)

    def _worker_args(self) -> list[str]:
        return ["--address", self.address, "--num-cpus", str(self.cpus)]

    def _check_alive(self) -> None:
        for p in self._procs:
            if p.poll() is not None:
                raise RuntimeError(f"a Ray node exited ({p.returncode}): see {self.log_dir}")

    def _wait_for_port(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self._check_alive()
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", self.port)) == 0:
                    return
            time.sleep(0.5)
        raise RuntimeError(f"the Ray head did not listen on {self.address} in {timeout_s:.0f} s")

    def _wait_for_workers(self, timeout_s: float, retries: int = 2) -> None:
        """Wait until every worker node has joined; a worker that exited while starting
        (Ray's own start-up timeout, seen on a loaded machine) is started again, up to
        ``retries`` times, each attempt logged to ``worker<i>-retry<k>.log``."""
        for attempt in range(retries + 1):
            joined = self._probe(timeout_s)
            if self._procs[0].poll() is not None:
                self._check_alive()  # the head exited: nothing to retry
            dead = [i for i, p in enumerate(self._procs[1:], start=1) if p.poll() is not None]
            if joined and not dead:
                return
            if not dead or attempt == retries:
                break
            for slot in dead:
                self._start(f"worker{slot - 1}-retry{attempt + 1}", self._worker_args(), slot)
        self._check_alive()
        raise RuntimeError(
            f"{self.workers} worker node(s) did not join in {timeout_s:.0f} s: "
            f"see {self.log_dir} and {self._temp}"
        )

    def _probe(self, timeout_s: float) -> bool:
        """True when ``self.workers`` nodes with CPUs are alive within ``timeout_s``."""
        # in a driver of its own: Ray reads the auth settings when it is imported
        probe = (
            "import sys, time, ray\n"
            "ray.init(address=sys.argv[1], logging_level='warning', log_to_driver=False)\n"
            "end = time.monotonic() + float(sys.argv[3])\n"
            "while time.monotonic() < end:\n"
            "    cpus = [n['Resources'].get('CPU', 0) for n in ray.nodes() if n['Alive']]\n"
            "    if sum(c > 0 for c in cpus) >= int(sys.argv[2]):\n"
            "        sys.exit(0)\n"
            "    time.sleep(0.5)\n"
            "sys.exit(1)\n"
        )
        cmd = [sys.executable, "-c", probe, self.address, str(self.workers), str(timeout_s)]
        with open(self.log_dir / "probe.log", "a") as log:
            proc = subprocess.run(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        return proc.returncode == 0

    def stop(self) -> None:
        """Stop the nodes started here: workers first, SIGTERM, then SIGKILL after 30 s."""
        for p in reversed(self._procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(self._procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        self._procs.clear()


def _compare(args: list[str], log_name: str, out: Path, env: dict[str, str]) -> float:
    """Run ``python -m training.tools.compare args`` (its output shown); its wall seconds."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "training.tools.compare", *args], env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{log_name} comparison failed (exit {proc.returncode}), see {out}")
    return time.perf_counter() - t0


def _episodes(doc: dict) -> dict:
    """What must be identical: every run's test episodes and the walker's."""
    runs = {f"{r['feedback']} s{r['seed']}": r["episodes"] for r in doc["runs"]}
    return {"runs": runs, "zero_action": doc["zero_action"]["episodes"]}


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser(MODULE, __doc__)
    ap.add_argument("--workers", type=positive_int, default=2, help="worker nodes")
    ap.add_argument(
        "--cpus-per-worker", type=positive_int, default=1, help="--num-cpus of each worker"
    )
    ap.add_argument("--object-store-mb", type=int, default=100, help="object store per node, MB")
    ap.add_argument("--out", type=Path, default=Path("out/ray-cluster"), help="output folder")
    ap.add_argument("--preset", choices=("quick", "full"), default="quick", help="grid size")
    ap.add_argument(
        "--steps", type=positive_int, default=None, help="env steps per run (default: preset)"
    )
    ap.add_argument(
        "--test-episodes",
        type=positive_int,
        default=None,
        help="test episodes (default: the preset's)",
    )
    ap.add_argument(
        "--video-steps", type=int, default=None, help="video cap, control steps (default: preset)"
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    args = ap.parse_args(argv)
    if args.object_store_mb < 80:
        fail(ap, f"--object-store-mb must be >= 80 (Ray's minimum), got {args.object_store_mb}")
    try:
        import ray  # noqa: F401
    except ImportError:
        fail(ap, "Ray is not installed: pip install -c constraints.txt -e '.[ray]'")
    if _ray_cli() is None:
        fail(ap, "the ray command is not on PATH")
    args.out = args.out.resolve()
    cluster_out = args.out / f"cluster-{args.workers}w"
    if cluster_out.exists():
        fail(ap, f"{cluster_out} exists (its runs would be read back, not run): remove it")
    overrides = list(args.overrides)
    if not any(o.startswith("vec_env=") for o in overrides):
        overrides.append("vec_env=dummy")
    grid = ["--preset", args.preset, "--no-progress"]
    for flag, value in (
        ("--steps", args.steps),
        ("--test-episodes", args.test_episodes),
        ("--video-steps", args.video_steps),
    ):
        if value is not None:
            grid += [flag, str(value)]
    local_out = args.out / "local"
    local_read_back = (local_out / "results.json").is_file()  # then its runs are read back
    print(f"local grid (no Ray) -> {local_out}", flush=True)
    local_args = [*grid, "--no-ray", "--out", str(local_out), *overrides]
    local_s = _compare(local_args, "local", local_out, _node_env({}))
    cluster_out.mkdir(parents=True)
    print(f"starting a Ray head and {args.workers} worker node(s) on this machine", flush=True)
    with LoopbackCluster(
        args.workers, args.cpus_per_worker, args.object_store_mb, cluster_out / "nodes"
    ) as cluster:
        print(f"cluster at {cluster.address}: head + {args.workers} worker(s)", flush=True)
        nodes = {"node_pids": cluster.pids, "temp_dir": cluster.temp_dir}
        cluster_s = _compare(
            [*grid, "--address", cluster.address, "--out", str(cluster_out), *overrides],
            "cluster",
            cluster_out,
            cluster.env,
        )
    local = json.loads((local_out / "results.json").read_text(encoding="utf-8"))
    remote = json.loads((cluster_out / "results.json").read_text(encoding="utf-8"))
    identical = _episodes(local) == _episodes(remote)
    check = {
        "workers": args.workers,
        "cpus_per_worker": args.cpus_per_worker,
        "identical": identical,
        "cluster_wall_s": cluster_s,
        "cluster_grid_wall_s": remote["wall_s"],
        "local_wall_s": local_s,
        "local_grid_wall_s": local["wall_s"],
        "local_read_back": local_read_back,
        **nodes,
    }
    (cluster_out / "cluster_check.json").write_text(json.dumps(check, indent=2), encoding="utf-8")
    print(
        f"{args.workers} worker(s): cluster grid {remote['wall_s']:.0f} s "
        f"({cluster_s:.0f} s with start-up), local grid {local['wall_s']:.0f} s"
        f"{' (read back, made before)' if local_read_back else ''}; "
        f"results {'identical' if identical else 'DIFFER'}"
    )
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
