"""A udpin channel owns its port (swarmctl/link/channel.py): a second agent started on the
same `udpin:` address is refused with the address named. With SO_REUSEADDR (pymavlink's
habit) Linux let the second socket bind too and gave it the autopilot's datagrams: two
agents flying one vehicle, or one that never hears it."""
from __future__ import annotations

import asyncio

import pytest
from _fake_autopilot import free_port

from swarmctl.link.channel import Channel


def test_a_second_udpin_channel_on_the_same_port_is_refused_and_the_first_keeps_it():
    async def body():
        port = free_port()
        first = Channel(f"udpin:127.0.0.1:{port}")
        await first.open(lambda msg: None)
        try:
            second = Channel(f"udpin:127.0.0.1:{port}")
            with pytest.raises(OSError) as err:
                await second.open(lambda msg: None)
            assert (f"cannot listen for the autopilot on UDP 127.0.0.1:{port}: Address already "
                    f"in use (another agent") in str(err.value)
        finally:
            await first.close()
        again = Channel(f"udpin:127.0.0.1:{port}")    # closed: the port is free at once
        await again.open(lambda msg: None)
        await again.close()
    asyncio.run(asyncio.wait_for(body(), 20))
