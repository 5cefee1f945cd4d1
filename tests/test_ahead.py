"""dynshape.ahead: whoever claims a group of kernels first builds it; the other waits or skips it."""

from __future__ import annotations

import multiprocessing
import time

import pytest

from dynshape import ahead

pytestmark = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="needs fork")
ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None


@pytest.fixture(autouse=True)
def _own_registry(monkeypatch):
    """Each test on a registry of its own: the session's (tests/conftest.py) stays as it was."""
    monkeypatch.setattr(ahead, "_PENDING", {})


def _build(group, claimed, seconds):
    """A builder: claim ``group``, take ``seconds`` to build it, set its event, then stay alive."""
    claim, ready = group
    claim.acquire()
    claimed.set()
    time.sleep(seconds)
    ready.set()
    time.sleep(30.0)


def _timed_wait(name, out=None):
    start = time.monotonic()
    ahead.wait_for(name)
    waited = time.monotonic() - start
    if out is not None:
        out.put(waited)
    return waited


def test_nothing_registered_returns_at_once():
    ahead.forget()
    assert _timed_wait(ahead.ROLLOUT) < 0.1


def test_waits_for_a_group_being_built_not_for_the_process():
    group, claimed = (ctx.Lock(), ctx.Event()), ctx.Event()
    proc = ctx.Process(target=_build, args=(group, claimed, 0.5), daemon=True)
    proc.start()
    try:
        assert claimed.wait(20.0)
        ahead.expect(proc, {ahead.LINEAR: group})
        assert 0.2 < _timed_wait(ahead.LINEAR) < 10.0
        assert group[1].is_set() and proc.is_alive()
        assert _timed_wait(ahead.LINEAR) < 0.1  # registered once: a second call does not wait
    finally:
        proc.kill()


def test_a_group_the_builder_has_not_claimed_is_claimed_here():
    group = (ctx.Lock(), ctx.Event())
    proc = ctx.Process(target=time.sleep, args=(30.0,), daemon=True)
    proc.start()
    try:
        ahead.expect(proc, {ahead.CROSSING: group})
        assert _timed_wait(ahead.CROSSING) < 0.1
        assert not group[0].acquire(block=False)  # held here: the builder will skip it
        assert not group[1].is_set()
    finally:
        proc.kill()


def test_a_builder_that_ends_without_the_group_ends_the_wait():
    group = (ctx.Lock(), ctx.Event())
    group[0].acquire()  # claimed by a builder that dies before it is done
    proc = ctx.Process(target=time.sleep, args=(0.3,), daemon=True)
    proc.start()
    ahead.expect(proc, {ahead.ROLLOUT: group})
    assert _timed_wait(ahead.ROLLOUT) < 10.0
    assert not group[1].is_set() and not proc.is_alive()


def test_another_process_does_not_wait_for_its_parents_builder():
    group = (ctx.Lock(), ctx.Event())
    group[0].acquire()
    builder = ctx.Process(target=time.sleep, args=(30.0,), daemon=True)
    builder.start()
    try:
        ahead.expect(builder, {ahead.ROLLOUT: group})
        out = ctx.Queue()
        worker = ctx.Process(target=_timed_wait, args=(ahead.ROLLOUT, out))
        worker.start()
        assert out.get(timeout=20.0) < 0.5
        worker.join(5.0)
    finally:
        builder.kill()
        ahead.forget()


def test_a_second_thread_waits_behind_the_first():
    """Phase 2's helper thread reaches the group while the main thread waits for it: it waits too
    (finding the registration gone, it compiled the kernel a second time beside the builder)."""
    from concurrent.futures import ThreadPoolExecutor

    group, claimed = (ctx.Lock(), ctx.Event()), ctx.Event()
    proc = ctx.Process(target=_build, args=(group, claimed, 0.8), daemon=True)
    proc.start()
    try:
        assert claimed.wait(20.0)
        ahead.expect(proc, {ahead.PATH: group})
        with ThreadPoolExecutor(2) as pool:
            first = pool.submit(_timed_wait, ahead.PATH)
            time.sleep(0.2)
            second = pool.submit(_timed_wait, ahead.PATH)
            assert first.result() > 0.4 and second.result() > 0.2
        assert group[1].is_set()
    finally:
        proc.kill()


def _signatures(kernel) -> set:
    return set(kernel.signatures)


def test_the_builders_phase_2_is_the_planners_signature():
    """What :func:`~dynshape.ahead.build.exercise_path` compiles is what the planner calls (another
    argument type would be another compile in the parent)."""
    from dynshape import paper
    from dynshape.ahead.build import exercise_path
    from dynshape.model import reference_arm
    from dynshape.planning import _integrators, plan_hit

    arm = reference_arm()
    exercise_path(arm)
    built = _signatures(_integrators.path_rk4) | _signatures(_integrators.hermite_dense)
    plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    assert _signatures(_integrators.path_rk4) | _signatures(_integrators.hermite_dense) == built


def test_the_hit_evaluator_takes_read_only_inputs_without_a_second_compile():
    """An ensemble's arrays are read-only; the evaluator passes writable ones (one signature)."""
    import numpy as np

    from dynshape.ahead.build import exercise_crossing
    from dynshape.analysis import _hit_kernel
    from dynshape.analysis.bat import bat_and_ball
    from dynshape.analysis.hitting import evaluate_hits_at
    from dynshape.dynamics import Dynamics
    from dynshape.model import reference_arm
    from dynshape.motion import SampledMotion

    arm = reference_arm()
    zeros = np.zeros((11, arm.n))
    nominal = SampledMotion(t=np.linspace(0.0, 0.01, 11), q=zeros, qd=zeros, qdd=zeros, tau=zeros,
                            tau_hold=zeros, control_period=1e-3)
    exercise_crossing(arm, nominal)
    built = _signatures(_hit_kernel.planar_hits)
    dyn = Dynamics(arm)
    geometry = bat_and_ball(arm, zeros[0], np.eye(arm.m)[0], target=dyn.position(zeros[:1])[0] + 0.01)
    t, q, pos = nominal.t.copy(), zeros[None].copy(), dyn.position(zeros)[None]
    for a in (t, q, pos):
        a.flags.writeable = False
    evaluate_hits_at(arm, geometry, t, q, pos)
    assert _signatures(_hit_kernel.planar_hits) == built
