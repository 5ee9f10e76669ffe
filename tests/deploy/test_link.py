"""The simulated network: latency delays every message by its amount (in simulated time), loss drops its share."""

import numpy as np
import pytest

from piezonav.deploy.link import Clock, Impairment, Link


def _pair(port: int, impairment: Impairment, time_scale: float = 1.0):
    clock = Clock(time_scale)
    rx = Link(f"udpin:127.0.0.1:{port}", clock, 245, 191)
    tx = Link(f"udpout:127.0.0.1:{port}", clock, 1, 1, impairment=impairment, seed=3)
    return clock, tx, rx


def _heartbeat(link):
    return link.mav.heartbeat_encode(2, 12, 0, 0, 3)


def test_latency_holds_each_message_back_in_simulated_time():
    clock, tx, rx = _pair(14_650, Impairment(latency_s=0.8), time_scale=4.0)   # 0.8 s simulated = 0.2 s wall
    try:
        t0 = clock.now()
        tx.send(_heartbeat(tx))
        assert rx.receive(0.4) == []                  # not before its time
        got = []
        while not got and clock.now() - t0 < 3.0:
            tx.flush()
            got = rx.receive(0.05)
        assert got and got[0].get_type() == "HEARTBEAT"
        assert 0.8 <= clock.now() - t0 < 1.3
    finally:
        tx.close()
        rx.close()


def test_loss_drops_its_share():
    clock, tx, rx = _pair(14_651, Impairment(loss=0.3))
    try:
        got = []
        for _ in range(400):                          # one at a time: a burst would overflow the socket's buffer
            tx.send(_heartbeat(tx))
            tx.flush()                                # what the loss let through is due at once (no latency)
            got += rx.receive(0.0)
        for _ in range(10):
            got += rx.receive(0.01)
        assert len(got) == pytest.approx(280, abs=3 * np.sqrt(400 * 0.3 * 0.7))
        assert tx.bytes_sent == len(got) * len(got[0].get_msgbuf())  # only what went out is counted
    finally:
        tx.close()
        rx.close()


@pytest.mark.parametrize("field, value", [("latency_s", -0.1), ("jitter_s", float("nan")), ("loss", 1.5)])
def test_bad_impairment_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Impairment(**{field: value})
