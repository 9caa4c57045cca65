"""Trial lifecycle, outcome rules, metrics, the SQLite store and the scoreboard."""
