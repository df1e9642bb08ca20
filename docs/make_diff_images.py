"""Makes the pictures of docs/diff-and-preview.md (run: python docs/make_diff_images.py).

Renders the demo animation (scenes/courtyard.usda, built by scenes/make_courtyard.py) every 4th
frame at 256x144 twice, with Blinn-Phong and with Phong highlights, then with the ``luces`` command:
a contact sheet of the first render (docs/images/courtyard-sheet.png) and a diff report of the two
(docs/images/diff-report.png, a headless Chromium screenshot of the report page).
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scenes"))
from make_courtyard import build  # noqa: E402

from renderer.cli import main  # noqa: E402

IMAGES = ROOT / "docs" / "images"
CHROMIUM = "/usr/bin/chromium"
FRAMES = "1:45x4"
SIZE = ["--width", "256", "--height", "144"]


def screenshot(page: Path, png: Path, work: Path) -> None:
    """A headless Chromium screenshot of ``page``, 1240 px wide."""
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={work / 'chromium'}", "--hide-scrollbars", "--window-size=1240,1400",
                    f"--screenshot={png}", page.resolve().as_uri()], check=True, capture_output=True, timeout=120)


def run() -> None:
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        scene = ROOT / "scenes" / "courtyard.usda"
        if not scene.exists():
            scene = work / "courtyard.usda"
            build(scene)
        ref, test = str(work / "blinn" / "courtyard.####.exr"), str(work / "phong" / "courtyard.####.exr")
        assert main(["render", str(scene), "--frames", FRAMES, *SIZE, "-o", ref, "--quiet"]) == 0
        assert main(["render", str(scene), "--frames", FRAMES, *SIZE, "--specular", "phong", "-o", test,
                     "--quiet"]) == 0
        assert main(["preview", ref, "--sheet", "--tile", "256", "--columns", "4",
                     "-o", str(IMAGES / "courtyard-sheet.png"), "-q"]) == 0
        code = main(["diff", ref, test, "--fail", "0.05", "--failpercent", "0.5", "--warn", "0.01",
                     "--report", str(work / "report"), "--top", "5"])
        print(f"luces diff exit code {code}")
        screenshot(work / "report" / "index.html", IMAGES / "diff-report.png", work)
    print(f"wrote {IMAGES / 'courtyard-sheet.png'} and {IMAGES / 'diff-report.png'}")


if __name__ == "__main__":
    run()
