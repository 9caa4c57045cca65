"""The local process launcher, the in-process runner and the `cbrsoccer` command."""
