"""Imported first by the forkserver of dlbatch's LocalCluster (cluster.py adds it to the
forkserver's preload list), never by dlbatch itself: the forkserver, and so every worker it
forks, ignores SIGINT. The forkserver starts with SIGINT blocked (inherited from dlbatch), so a
Ctrl-C that comes before this import stays pending, and setting SIG_IGN discards it. The mask
is left as inherited: the workers, and the dlrender they start, keep SIGINT blocked as well."""

import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
