"""Test-wide settings: one torch thread (small networks; oversubscribed threads slow shared CI cores)."""

import os

import torch as th

os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the subprocesses the CLI and sweep tests start
os.environ.setdefault("MUJOCO_GL", "egl")
th.set_num_threads(1)
