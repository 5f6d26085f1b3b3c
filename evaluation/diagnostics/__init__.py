"""Physics probes and log analyses behind the replays' documented findings (not speed
benchmarks: those are in ``bench/``). Each is a module with a ``main(argv)`` entry point:

    python -m evaluation.diagnostics.iron_drag [--index 4]            # where one ironing pass pushes the cloth
    python -m evaluation.diagnostics.iron_tunnelling [--index 4]      # garment nodes inside the board, where a failure happens
    python -m evaluation.diagnostics.iron_normalisation [--index 9]   # a scan's WiLD extremes: min-max vs percentile
    python -m evaluation.diagnostics.unfold_stopping                  # stopping rules scored from logged trials
"""
