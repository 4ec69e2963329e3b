"""The progress bar: one redrawn line on a terminal, plain lines elsewhere."""

import io

from gplvm_ik._progress import ProgressBar


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_file_or_pipe_gets_a_few_plain_lines_and_no_carriage_return():
    out = io.StringIO()
    bar = ProgressBar(1000, label="training", stream=out)
    for i in range(1001):
        bar.update(i, f"L_GP {i}")
    bar.close()
    text = out.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 11  # 0%, 10%, ..., 100%
    assert lines[0].startswith("training   0% 0/1000") and lines[-1].startswith("training 100% 1000/1000")
    assert lines[-1].endswith("L_GP 1000")


def test_a_loop_that_stops_short_ends_with_its_last_state():
    out = io.StringIO()
    bar = ProgressBar(100, label="training", stream=out)
    for i in range(58):  # converged at 57 of at most 100 iterations
        bar.update(i, f"L_GP {i}")
    bar.close("converged")
    lines = out.getvalue().splitlines()
    assert lines[-2].startswith("training  57% 57/100") and lines[-2].endswith("L_GP 57")
    assert lines[-1] == "training converged"
    assert len(lines) == 8  # 0% .. 50%, the last state, the message


def test_a_quiet_stretch_still_logs_every_log_interval():
    out = io.StringIO()
    bar = ProgressBar(10_000, stream=out, log_interval=0.0)
    for i in range(5):
        bar.update(i)
    assert len(out.getvalue().splitlines()) == 5


def test_a_terminal_gets_one_redrawn_line():
    out = _Terminal()
    bar = ProgressBar(100, label="solving IK", stream=out, interval=0.0)
    for i in range(101):
        bar.update(i)
    bar.close()
    text = out.getvalue()
    assert text.count("\r") == 101 and text.count("\n") == 1
    assert text.rstrip("\n").rsplit("\r", 1)[1].startswith("solving IK [" + "#" * 30 + "] 100/100")
