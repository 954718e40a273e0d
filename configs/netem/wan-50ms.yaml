# A continental WAN path: 50 ms one way, 10 ms jitter, 2% random loss (the thesis' Fig. C.4b case plus loss).
description: "50 ms +- 10 ms, 2% loss"
netem: "delay 50ms 10ms distribution normal loss random 2%"
