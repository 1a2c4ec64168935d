# Landmark engine (seed 003, issue 12).
