"""How the tests' processes compile: XLA's older CPU emitters, which compile small programs in half the time.

With them seeds vmapped side by side, each over two devices, round apart from
the same seeds run alone, so a claim that holds bit for bit under XLA's default
emitters (what `qdframe run` uses) is checked in a process started with
`fusion_emitters`.
"""

OLDER_EMITTERS = "--xla_cpu_use_fusion_emitters=false"


def fusion_emitters(flags: str) -> str:
    """``flags`` (an ``XLA_FLAGS`` value) without the tests' older emitters: XLA's default CPU emitters."""
    return " ".join(flag for flag in flags.split() if flag != OLDER_EMITTERS)
