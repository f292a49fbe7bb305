"""Print the fuzzer's counts (accepted / refused per loader) at the end of the run."""

from fuzz.harness import COUNTS


def pytest_terminal_summary(terminalreporter):
    if not COUNTS:
        return
    terminalreporter.section("fuzzer: cases per loader")
    for loader in sorted(COUNTS):
        c = COUNTS[loader]
        terminalreporter.write_line(f"{loader:>22}: {c['accepted'] + c['refused']:4d} cases, "
                                    f"{c['accepted']:4d} accepted and valid, "
                                    f"{c['refused']:4d} refused in one line")
