#!/usr/bin/python3
"""check_report_page.py — brrdfctl report's page, opened in a real browser and read as a scientist would.

    check_report_page.py BRRDFCTL WRITE_TRUTH_SESSION WORKDIR

Writes a session whose table is fluorescent-orange's exact truth at N = 16, marked calibrated
(brrdf_write_truth_session --calibrated; bins no direction pair reaches stay empty), runs
`brrdfctl report` on it, then checks:
  * report.json: every accuracy class scores the truth against itself exact, and the
    representation choice is made for three scenes;
  * figures.json: every figure's colour range is set by the values it shows (the slice's range once
    came from a truth bin three decades above anything drawn);
  * every figure exists as PNG, PDF and SVG, and the page links each;
  * headless Chromium (Debian's chromium + chromium-driver, through Selenium) loads index.html with
    every <img> decoded (naturalWidth > 0) and no console error or failed resource.
"""
import json
import os
import shutil
import subprocess
import sys


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def shown_values(panel):
    for row in panel.get("values", []):
        for v in row:
            if v is not None:
                yield v


def check_figures(folder):
    with open(os.path.join(folder, "figures.json")) as f:
        figures = json.load(f)["figures"]
    names = [fig["name"] for fig in figures]
    for needed in ("accuracy", "matrix-1", "spectra", "slice-1", "renderings", "representations", "rig-time"):
        if needed not in names:
            fail("figures.json has no figure %r (has %s)" % (needed, names))
    for fig in figures:
        for ext in ("png", "pdf", "svg"):
            path = os.path.join(folder, "%s.%s" % (fig["name"], ext))
            if not os.path.isfile(path) or os.path.getsize(path) == 0:
                fail("figure %s has no %s" % (fig["name"], path))
        if fig["kind"] in ("matrix", "slice") and fig.get("scale", "log") == "log":
            values = [v for p in fig["panels"] for v in shown_values(p)]
            if not values:
                continue
            top = max(values)
            # The range's top is the largest value drawn: not above it (a dark figure), not below it.
            if abs(fig["vmax"] - top) > 1e-9 * max(1.0, abs(top)):
                fail("figure %s: colour range top %g but the largest value shown is %g" % (fig["name"], fig["vmax"], top))
    print("figures.json: %d figures, each as PNG, PDF and SVG; every log colour range set by its values" % len(figures))
    return names


def check_in_browser(folder, names):
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as e:
        fail("selenium is not installed (Debian python3-selenium): %s" % e)
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--allow-file-access-from-files"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        driver.get("file://" + os.path.abspath(os.path.join(folder, "index.html")))
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]);")
        broken = [src for src, complete, width in images if not complete or width == 0]
        if broken:
            fail("the page has images the browser could not load: %s" % broken)
        srcs = {src for src, _, _ in images}
        missing = [n for n in names if n + ".png" not in srcs]
        if missing:
            fail("figures not on the page: %s" % missing)
        links = driver.execute_script("return Array.from(document.links).map(a => a.getAttribute('href'));")
        for n in names:
            for ext in ("pdf", "svg"):
                if "%s.%s" % (n, ext) not in links:
                    fail("the page does not link %s.%s" % (n, ext))
        errors = [e for e in driver.get_log("browser") if e.get("level") in ("SEVERE", "ERROR")]
        if errors:
            fail("console errors: %s" % errors)
        title = driver.title
    finally:
        driver.quit()
    print("chromium: %r loaded, %d images decoded, every figure's PDF and SVG linked, no console error"
          % (title, len(images)))


def main(argv):
    if len(argv) != 4:
        sys.stderr.write(__doc__)
        return 2
    brrdfctl, writer, work = argv[1:]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    session = os.path.join(work, "truth.h5")
    subprocess.run([writer, "fluorescent-orange", session, os.path.join(work, "truth.json"), "--calibrated"], check=True)
    folder = os.path.join(work, "report")
    run = subprocess.run([brrdfctl, "--json", "report", session, "-o", folder, "--truth", "fluorescent-orange"],
                         capture_output=True, text=True)
    if run.returncode != 0:
        fail("brrdfctl report failed (%d): %s %s" % (run.returncode, run.stdout, run.stderr))
    result = json.loads(run.stdout)
    if not result["vector_figures"]:
        fail("report.json lists no vector figures")
    # The table is the truth, calibrated: every class with entries scores it exact.
    for c in result["accuracy"]["classes"]:
        if c["entries"] and c["relative_rmse"] > 1e-5:
            fail("the truth scored against itself: %s" % c)
    if len(result["representations"]) != 3:
        fail("no representation choice for three scenes: %s" % result.get("representation_note"))
    names = check_figures(folder)
    check_in_browser(folder, names)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
