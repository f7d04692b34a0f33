"""Helpers shared by the process-level tests (kept outside conftest so they can be imported)."""
from pathlib import Path


def children_of(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def cmd_of(pid: int) -> str:
    """A short name of a swarm child: its module and groups."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return str(pid)
    argv = [a.decode(errors="replace") for a in argv]
    if "-m" in argv:
        name = argv[argv.index("-m") + 1]
        if "--groups" in argv:
            name += ":" + argv[argv.index("--groups") + 1]
        return name
    return str(pid)


def wait_for(pred, timeout: float, what: str) -> None:
    """Poll ``pred`` every 0.1 s until true; AssertionError naming ``what`` after ``timeout``."""
    import time
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")
