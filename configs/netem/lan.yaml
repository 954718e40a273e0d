# A campus LAN: 1 ms one way, 0.2 ms jitter, no loss.
description: "1 ms +- 0.2 ms"
netem: "delay 1ms 200us"
