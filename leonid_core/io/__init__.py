"""I/O: atomic writes, caches, downloads (CelesTrak, Space-Track, MSFC, space weather), the TLE store."""
