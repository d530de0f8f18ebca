"""The picture and comparison pool outlives no web process: a server killed with SIGKILL cannot
shut its pool down, so each worker watches its parent and ends with it (with the resource
tracker the spawn context starts). Real processes: a child that owns a pool, then SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[2]
OWNER = """
import asyncio, json, os, sys
from app.web.jobs import Jobs
jobs = Jobs(workers=2)
print(json.dumps({"worker": asyncio.run(jobs.run("someone", os.getpid))}), flush=True)
sys.stdin.read()  # hold the pool until killed
"""


def test_pool_workers_end_when_the_web_process_is_sigkilled():
    owner = subprocess.Popen(
        [sys.executable, "-c", OWNER],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    children: list[psutil.Process] = []
    try:
        worker = json.loads(owner.stdout.readline())["worker"]
        children = psutil.Process(owner.pid).children(recursive=True)
        assert worker in [c.pid for c in children]  # a pool worker really ran the job
        owner.send_signal(signal.SIGKILL)
        owner.wait(timeout=10)
        _, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, f"left behind after the owner's SIGKILL: {[(p.pid, p.name()) for p in alive]}"
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()
        for child in children:  # only what this test started
            if child.is_running():
                child.kill()
