"""Write the kill rate and the surviving mutants of the last `mutmut run` to a Markdown report (make mutants)."""

import collections
import subprocess
import sys
from pathlib import Path


def main(out: str) -> int:
    done = subprocess.run([str(Path(sys.executable).parent / "mutmut"), "results", "--all", "true"],
                          capture_output=True, text=True)
    rows = [line.strip().rsplit(": ", 1) for line in done.stdout.splitlines() if ": " in line]
    status = collections.Counter(s for _, s in rows)
    killed, survived = status.get("killed", 0), status.get("survived", 0)
    judged = killed + survived
    per_function = collections.Counter(name.rsplit("__mutmut_", 1)[0] for name, s in rows if s == "survived")
    lines = [
        "# Mutation testing (make mutants)", "",
        f"- mutants: {len(rows)}; killed {killed}, survived {survived}, other {dict((k, v) for k, v in status.items() if k not in ('killed', 'survived'))}",
        f"- kill rate: {100 * killed / judged:.1f} % of the judged mutants" if judged else "- kill rate: no mutant judged",
        "", "| function | surviving mutants |", "|---|---|",
        *[f"| `{f}` | {n} |" for f, n in per_function.most_common()], "",
        "`mutmut show NAME` prints a mutant; `mutmut results` lists them all.", "",
    ]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text("\n".join(lines), encoding="utf-8")
    print(f"{out}: kill rate {100 * killed / max(judged, 1):.1f} % ({killed}/{judged})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "reports/mutants.md"))
