# No impairment: loopback as it is.
description: "no emulated impairment"   # shown by tools
netem: "delay 0ms"                        # tc-netem syntax (netem/ parses it)
