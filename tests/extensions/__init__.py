"""One of each extension a newcomer writes, each in a file of its own and
registered there: a log reader, a loop effect, a sharing step."""
