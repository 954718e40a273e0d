# An intercontinental path: 100 ms one way, 20 ms jitter (the thesis: unstable without lower gains), 1% loss.
description: "100 ms +- 20 ms, 1% loss"
netem: "delay 100ms 20ms distribution normal loss random 1%"
