"""python -m pi_jax.sweep --executor slurm against a real single-node SLURM cluster on localhost.

The fixture starts munged, slurmctld and slurmd (Debian: `apt-get install slurm-wlm munge`)
from a config in a temporary folder (SLURM_CONF), as root; the tests are skipped, saying why,
where that cannot be done.
"""

import os
import pathlib
import re
import shutil
import socket
import subprocess
import time

import pytest
import yaml
from conftest import run_sweep

from pi_jax.run.directory import read_metrics, saved_updates

pytestmark = pytest.mark.slow  # starts a SLURM cluster and trains through it

ROOT = pathlib.Path(__file__).resolve().parent.parent
DAEMONS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "scancel")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def slurm_conf(folder: pathlib.Path, host: str) -> str:
    return f"""\
ClusterName=pijaxtest
SlurmctldHost={host}
AuthType=auth/munge
CredType=cred/munge
# cred_expire is also how long a requeued job waits before it starts again (default 120 s)
AuthInfo=socket={folder}/munge.socket,cred_expire=10
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SlurmUser=root
SlurmdUser=root
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
SlurmctldPidFile={folder}/slurmctld.pid
SlurmdPidFile={folder}/slurmd.pid
SlurmdSpoolDir={folder}/spool
StateSaveLocation={folder}/state
SlurmctldLogFile={folder}/slurmctld.log
SlurmdLogFile={folder}/slurmd.log
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
NodeName={host} CPUs={os.cpu_count()} RealMemory=4000 State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
"""


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """A running one-node SLURM cluster; yields the environment its commands need."""
    missing = [name for name in DAEMONS if shutil.which(name) is None]
    if missing:
        pytest.skip(f"SLURM is not installed ({', '.join(missing)} not found; Debian: apt-get install slurm-wlm munge)")
    if os.geteuid() != 0:
        pytest.skip("a local SLURM test cluster needs root (slurmd starts jobs as their user)")
    folder = tmp_path_factory.mktemp("slurm")
    for name in ("state", "spool"):
        (folder / name).mkdir()
    key = folder / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o600)
    host = socket.gethostname()
    (folder / "slurm.conf").write_text(slurm_conf(folder, host))
    env = {**os.environ, "SLURM_CONF": str(folder / "slurm.conf")}
    subprocess.run(
        [
            "munged",
            "--force",
            f"--key-file={key}",
            f"--socket={folder}/munge.socket",
            f"--pid-file={folder}/munged.pid",
            f"--log-file={folder}/munged.log",
            f"--seed-file={folder}/munge.seed",
        ],
        check=True,
    )
    subprocess.run(["slurmctld", "-f", env["SLURM_CONF"]], check=True, env=env)
    subprocess.run(["slurmd", "-f", env["SLURM_CONF"]], check=True, env=env)
    try:
        deadline = time.monotonic() + 60
        while "idle" not in subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True, text=True).stdout:
            if time.monotonic() > deadline:
                pytest.skip(f"the local SLURM cluster did not come up (see {folder}/slurmctld.log)")
            time.sleep(0.5)
        yield env
    finally:
        for name in ("slurmd", "slurmctld", "munged"):
            pid = folder / f"{name}.pid"
            if pid.is_file():
                subprocess.run(["kill", pid.read_text().strip()], check=False)


def jobs_left(env) -> list[str]:
    out = subprocess.run(["squeue", "-h", "-o", "%i %T"], env=env, capture_output=True, text=True).stdout
    return out.split("\n")[:-1]


def wait_for_queue_to_empty(env, timeout=600.0) -> None:
    deadline = time.monotonic() + timeout
    while jobs_left(env):
        assert time.monotonic() < deadline, f"SLURM jobs still queued: {jobs_left(env)}"
        time.sleep(1.0)


def sweep(env, *args) -> subprocess.CompletedProcess:
    return run_sweep(*args, env=env, timeout=300)


def test_a_grid_is_one_job_array_whose_cells_complete(slurm, tmp_path):
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump({"base": "tiny", "out": str(tmp_path / "out"), "grid": {"policy": ["pi", "mlp"]}}))
    submitted = sweep(slurm, path, "--executor", "slurm", "--slurm", "cpus_per_task=1")
    assert submitted.returncode == 0, submitted.stderr
    array = re.search(r"submitted 2 cells as SLURM job array (\d+) \(2 at a time\)", submitted.stdout)
    assert array, submitted.stdout
    (script,) = (tmp_path / "out" / ".submitit").glob("*_submission.sh")
    text = script.read_text()
    assert (
        "#SBATCH --array=0-1%2" in text and "#SBATCH --signal=USR2@90" in text and "#SBATCH --cpus-per-task=1" in text
    )
    wait_for_queue_to_empty(slurm)
    status = sweep(slurm, path, "--status").stdout
    assert "2 completed" in status, status + "".join(
        p.read_text() for p in (tmp_path / "out" / ".submitit").glob("*.out")
    )
    for policy in ("pi", "mlp"):
        assert (tmp_path / "out" / f"brax-inverted_pendulum-{policy}" / "eval.json").is_file()


def test_a_warned_job_saves_is_requeued_and_resumes_where_it_stopped(slurm, tmp_path):
    """SLURM's warning signal (USR2, submitit's `--signal`) before a time limit or a preemption."""
    out = tmp_path / "out"
    path = tmp_path / "long.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "base": "tiny",
                "out": str(out),
                "steps": 64 * 400,
                "set": {"checkpoint_every": 4},
                "grid": {"policy": ["mlp"]},
            }
        )
    )
    run = out / "brax-inverted_pendulum-mlp"
    submitted = sweep(slurm, path, "--executor", "slurm")
    assert submitted.returncode == 0, submitted.stderr
    job = re.search(r"job array (\d+)", submitted.stdout).group(1)
    deadline = time.monotonic() + 300
    while not saved_updates(run):
        assert time.monotonic() < deadline and jobs_left(slurm), "the job ended or never wrote a checkpoint"
        time.sleep(0.2)
    subprocess.run(["scancel", "--signal=USR2", job], env=slurm, check=True)
    wait_for_queue_to_empty(slurm, timeout=900)
    log = "".join(p.read_text() for p in (out / ".submitit").glob("*_log.out"))
    assert "Requeued job" in log and "--resume" in log, log
    rows = read_metrics(run)
    keys = [(int(r["update"]), int(r["seed"])) for r in rows]
    assert len(keys) == len(set(keys)) == 400 * 2
    assert "1 completed" in sweep(slurm, path, "--status").stdout
