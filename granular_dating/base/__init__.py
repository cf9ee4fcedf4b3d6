"""The foundation every layer stands on: input checks and the package's errors
(:mod:`.validation`), text and scene files (:mod:`.textfile`), the on-disk formats of a
result (:mod:`.diskio`), the cache of certified tables (:mod:`.cache`) and progress bars
(:mod:`.progress`).  It imports nothing of the package above it."""
