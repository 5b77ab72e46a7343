"""The whole suite: the test processes' children take Ctrl-C as a user's processes do.

A test run started as a background job (``./test.sh &``, or by a runner without job control)
inherits SIGINT ignored, and an ignored signal stays ignored across ``exec``: every node
process a test starts would then ignore the SIGINT that the test sends it. A handler is
reset to the default on ``exec``, so installing Python's own handler here gives each child
the default disposition, whatever the shell did.
"""

import signal

signal.signal(signal.SIGINT, signal.default_int_handler)
