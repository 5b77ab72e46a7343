"""Tests of the commands, one file per command (a package: a name may repeat one of core/)."""
