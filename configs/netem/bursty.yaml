# A congested path: 30 ms +- 5 ms with Gilbert-Elliott burst loss (about 3% average, in bursts).
description: "30 ms +- 5 ms, burst loss"
netem: "delay 30ms 5ms loss gemodel 1% 30% 100% 0%"
