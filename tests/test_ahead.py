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
