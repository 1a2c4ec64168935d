# Marker engine (seed 002, issue 13).
