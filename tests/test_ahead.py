"""dynshape.ahead: the wait for a group of kernels another process is compiling."""

from __future__ import annotations

import multiprocessing
import time

import pytest

from dynshape import ahead

fork = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="needs fork")


def _set_after(event, seconds):
    time.sleep(seconds)
    event.set()
    time.sleep(30.0)  # the group is ready long before the process ends


def _die_after(seconds):
    time.sleep(seconds)


def test_nothing_pending_returns_at_once():
    ahead.forget()
    start = time.monotonic()
    ahead.wait_for(ahead.ROLLOUT)
    assert time.monotonic() - start < 0.1


@fork
def test_waits_for_the_group_not_for_the_process():
    ctx = multiprocessing.get_context("fork")
    ready = {ahead.PREDICTION: ctx.Event()}
    proc = ctx.Process(target=_set_after, args=(ready[ahead.PREDICTION], 0.5), daemon=True)
    proc.start()
    try:
        ahead.expect(proc, ready)
        start = time.monotonic()
        ahead.wait_for(ahead.PREDICTION)
        waited = time.monotonic() - start
        assert ready[ahead.PREDICTION].is_set() and proc.is_alive()
        assert 0.3 < waited < 10.0
        start = time.monotonic()
        ahead.wait_for(ahead.PREDICTION)  # registered once: the second call does not wait
        assert time.monotonic() - start < 0.1
    finally:
        proc.kill()


@fork
def test_a_builder_that_ends_without_the_group_ends_the_wait():
    ctx = multiprocessing.get_context("fork")
    ready = {ahead.ROLLOUT: ctx.Event()}
    proc = ctx.Process(target=_die_after, args=(0.3,), daemon=True)
    proc.start()
    ahead.expect(proc, ready)
    ahead.wait_for(ahead.ROLLOUT)
    assert not ready[ahead.ROLLOUT].is_set() and not proc.is_alive()


@fork
def test_another_process_does_not_wait_for_its_parents_builder():
    ctx = multiprocessing.get_context("fork")
    ready = {ahead.ROLLOUT: ctx.Event()}
    builder = ctx.Process(target=_die_after, args=(30.0,), daemon=True)
    builder.start()
    try:
        ahead.expect(builder, ready)
        out = ctx.Queue()
        worker = ctx.Process(target=_timed_wait, args=(out,))
        worker.start()
        assert out.get(timeout=20.0) < 0.5
        worker.join(5.0)
    finally:
        builder.kill()
        ahead.forget()


def _timed_wait(out):
    start = time.monotonic()
    ahead.wait_for(ahead.ROLLOUT)
    out.put(time.monotonic() - start)
