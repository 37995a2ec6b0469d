"""pybullet imported quietly: what C code prints on the standard streams becomes a debug log."""

from __future__ import annotations

import logging
import os

from stackplan.physics.bullet import BulletClient, pybullet, quiet


def test_what_is_written_to_the_descriptors_is_logged_not_shown(capfd, caplog):
    with caplog.at_level(logging.DEBUG, logger="stackplan.physics.bullet"), quiet():
        os.write(1, b"a banner on fd 1\n")
        os.write(2, b"a warning on fd 2\n")
    shown = capfd.readouterr()
    assert shown.out == "" and shown.err == ""
    assert [r.getMessage() for r in caplog.records] == ["a banner on fd 1", "a warning on fd 2"]
    os.write(1, b"after\n")  # the descriptors are back
    assert capfd.readouterr().out == "after\n"


def test_only_the_descriptors_named_are_silenced(capfd):
    with quiet(fds=(1,)):
        os.write(1, b"hidden\n")
        os.write(2, b"shown\n")
    shown = capfd.readouterr()
    assert shown.out == "" and shown.err == "shown\n"


def test_it_is_the_real_pybullet():
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        assert client.isConnected()
    finally:
        client.disconnect()
