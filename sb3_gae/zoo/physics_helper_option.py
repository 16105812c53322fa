"""
``sb3-gae train --physics-helper {auto,on,off}``: whether the batched robots' training env steps half of its
worlds in a helper process (:class:`sb3_gae.zoo.vec_env.GaeSB3VecEnv`'s ``helper_process``).

A trainer with the helper keeps two processes spinning between steps (itself, waiting for the helper's rows, and
the helper, waiting for the next step), so ``auto`` turns it on only when two cores are free for them: it claims
two CPU slots (:func:`gae_envs.helper.claim_cpu_slots`: one ``flock``-ed file per core this process may run on,
shared by every process of the user) and holds them for the whole run. Where fewer are free (another
``sb3-gae train`` with its helper on the same cores, a sweep's other worker) it leaves the helper off and says
why on stderr. ``sb3-gae sweep run --workers N`` tells its cells that N trainers share the machine
(:data:`TRAINERS_ENV`): ``auto`` then needs 2 N cores, so that the workers' trainers and helpers never outnumber
them (measured with ``benchmarks/helper_auto.py``: two trainers on 2 cores made 36 300 steps/s without a helper,
28 400 with one of them using it, 13 900 with both). ``on`` claims the slots it can get (so that an ``auto`` run
beside it sees them taken) and is on either way; ``off`` claims none.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["CHOICES", "TRAINERS_ENV", "physics_helper"]

#: the values of ``--physics-helper``
CHOICES = ("auto", "on", "off")
#: the environment variable that says how many trainers share this machine's cores (set by ``sb3-gae sweep run``)
TRAINERS_ENV = "SB3_GAE_TRAINERS"


@contextlib.contextmanager
def physics_helper(
    value: str, algo: str, env_id: str, batched: bool, *, who: str = "sb3-gae train: --physics-helper "
) -> Iterator[bool]:
    """
    Resolve ``--physics-helper`` for one ``sb3-gae train`` run, holding its CPU slots until the ``with`` ends.

    ``auto`` is on for ``gae_trpo`` (whose collector runs torch on one thread beside the helper) on a GAE robot
    stepped batched (``--vec-env dummy``), on a system that runs the helper (:func:`gae_envs.helper.supported`),
    when two CPU slots are free.

    :param value: ``auto``, ``on`` or ``off``
    :param algo: the run's algorithm (rl-zoo3's ``--algo``)
    :param env_id: the run's env id
    :param batched: whether the GAE robots run batched (``--vec-env dummy``)
    :param who: how the messages on stderr name the option (``make_model`` names its argument)
    :return: (yields) whether the training env uses the helper
    """
    if value not in CHOICES:
        raise ValueError(f"--physics-helper must be auto, on or off, got {value!r}")
    if value == "off":
        yield False
        return
    import gae_envs
    import gae_envs.vector
    from gae_envs.helper import claim_cpu_slots, cpu_slot_folder, supported
    from sb3_gae.zoo.registry import ALGO_NAME

    usable = batched and env_id in gae_envs.ENV_IDS and supported()
    if value == "auto" and not (usable and algo == ALGO_NAME):
        yield False
        return
    total = gae_envs.vector.available_cores()
    trainers = _trainers()
    if value == "auto" and total < 2 * trainers:
        print(
            f"{who}auto: off, {trainers} trainers share the {total} cores this process may "
            f"run on ({TRAINERS_ENV}); a helper needs a core of its own",
            file=sys.stderr,
        )
        yield False
        return
    slots = claim_cpu_slots(2, total=total) if usable else None
    if slots is None and value == "on" and usable:
        slots = claim_cpu_slots(1, total=total)
    if value == "auto":
        if slots is None and total < 2:
            print(f"{who}auto: off, this process may run on {total} core", file=sys.stderr)
        elif slots is None:
            print(
                f"{who}auto: off, no 2 of the {total} CPU slots are free (other trainers "
                f"and their helpers spin on those cores; the slots' lock files are in {cpu_slot_folder()})",
                file=sys.stderr,
            )
        else:
            print(f"{who}auto: on (CPU slots {slots.indices} of {total})", file=sys.stderr)
    try:
        yield value == "on" or slots is not None
    finally:
        if slots is not None:
            slots.release()


def _trainers() -> int:
    """How many trainers share this machine (:data:`TRAINERS_ENV`, default 1)."""
    value = os.environ.get(TRAINERS_ENV, "1")
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"{TRAINERS_ENV} must be a positive integer (the trainers sharing this machine), got {value!r}")
    return int(value)
