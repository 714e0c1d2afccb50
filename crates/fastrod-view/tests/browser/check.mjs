// Opens a fastrod view page in the system's headless Chromium and exercises it like a user:
// waits for it to load, takes screenshots, drags the timeline, orbits the camera, plays,
// steps, toggles a layer. Writes <outdir>/report.json and the screenshots; the assertions
// are made by crates/fastrod-view/tests/browser.rs (the screenshots are compared there).
//
//   node check.mjs <page.html> <outdir>            the full check
//   node check.mjs --measure <page.html> [runs]    open times only (prints JSON)
//   node check.mjs --screenshot <page.html> <out.png> [frame] [WxH]
//                                                  a picture of the page at a frame
//   node check.mjs --screenshots <page.html>...    each page at its first frame, as
//                                                  <page>.png; fails on any error
//
// The browser: $FASTROD_CHROMIUM, else /usr/bin/chromium. No browser is downloaded.
import { chromium } from "playwright-core";
import { mkdirSync, writeFileSync } from "node:fs";
import { resolve } from "node:path";
import { pathToFileURL } from "node:url";

const args = process.argv.slice(2);
const measure = args[0] === "--measure";
const screenshot = args[0] === "--screenshot";
const screenshots = args[0] === "--screenshots";
if (measure || screenshot || screenshots) args.shift();
let page_path = resolve(args[0]);
let url = pathToFileURL(page_path).href;
const executablePath = process.env.FASTROD_CHROMIUM || "/usr/bin/chromium";

// the flags that work on a closed-network, GPU-less machine (as root: no sandbox)
const browser = await chromium.launch({
  executablePath,
  headless: true,
  args: [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader",
  ],
});

async function open(context) {
  const page = await context.newPage();
  const log = { errors: [], warnings: [] };
  page.on("console", (m) => {
    if (m.type() === "error") log.errors.push(m.text());
    else if (m.type() === "warning") log.warnings.push(m.text());
  });
  let crashed;
  const crash = new Promise((_, reject) => { crashed = reject; });
  crash.catch(() => {}); // later errors are in log.errors
  page.on("pageerror", (e) => {
    log.errors.push("uncaught: " + e.message);
    crashed(new Error("the page threw: " + e.message));
  });
  const started = Date.now();
  await page.goto(url, { waitUntil: "load", timeout: 60000 });
  // ready, or an error the page shows, or an uncaught exception (then fail at once)
  await Promise.race([
    page.waitForFunction(() => window.fastrodView && (window.fastrodView.ready || window.fastrodView.error), null, { timeout: 60000 }),
    crash,
  ]);
  const wall = Date.now() - started;
  const state = await page.evaluate(() => ({ openMs: fastrodView.openMs, timings: fastrodView.timings, error: fastrodView.error, frames: fastrodView.frames, layers: fastrodView.layers }));
  return { page, log, wall, state };
}

const waitDrawn = (page, frame) =>
  page.waitForFunction((f) => fastrodView.drawnFrame === f, frame, { timeout: 10000 });
const drawCount = (page) => page.evaluate(() => fastrodView.drawn);
// waits until the page has drawn again since it had drawn `n` times (and the frame settled)
const drawnSince = async (page, n) => {
  await page.waitForFunction((k) => fastrodView.drawn > k, n, { timeout: 10000 });
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
};

try {
  if (screenshots) {
    for (const p of args) {
      page_path = resolve(p);
      url = pathToFileURL(page_path).href;
      const context = await browser.newContext({ viewport: { width: 1280, height: 760 } });
      const { page, log, state } = await open(context);
      if (state.error || log.errors.length) throw new Error(`${p}: ${state.error || log.errors.join("; ")}`);
      await waitDrawn(page, 0);
      await page.screenshot({ path: page_path.replace(/\.html$/, "") + ".png" });
      await context.close();
      console.log(`${p}: ok`);
    }
  } else if (screenshot) {
    const [w, h] = (args[3] || "1280x760").split("x").map((v) => parseInt(v, 10));
    const context = await browser.newContext({ viewport: { width: w, height: h } });
    const { page, log, state } = await open(context);
    if (state.error || log.errors.length) throw new Error(`the page failed: ${state.error || log.errors.join("; ")}`);
    const frame = args[2] === undefined ? Math.floor((2 * state.frames) / 3) : parseInt(args[2], 10);
    await page.evaluate((f) => fastrodView.setFrame(f), frame);
    await waitDrawn(page, frame);
    await page.screenshot({ path: resolve(args[1]) });
    console.log(`${resolve(args[1])}: frame ${frame} of ${page_path}`);
  } else if (measure) {
    const runs = parseInt(args[1] || "3", 10);
    const results = [];
    for (let i = 0; i < runs; i++) {
      const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
      const { log, wall, state } = await open(context);
      results.push({ wall_ms: wall, open_ms: state.openMs, timings: state.timings, errors: log.errors });
      await context.close();
    }
    console.log(JSON.stringify({ page: page_path, runs: results }));
  } else {
    const out = resolve(args[1]);
    mkdirSync(out, { recursive: true });
    const context = await browser.newContext({ viewport: { width: 1280, height: 800 }, deviceScaleFactor: 1 });
    const { page, log, wall, state } = await open(context);
    const report = { page: page_path, wall_ms: wall, ...state, steps: {} };
    const shot = async (name) => {
      await page.locator("#gl").screenshot({ path: `${out}/${name}.png` });
      return `${out}/${name}.png`;
    };
    if (!state.error) {
      await waitDrawn(page, 0);
      report.steps.first = { frame: 0, gl: await shot("frame0") };
      await page.screenshot({ path: `${out}/page.png` });
      // drag the timeline's thumb to 80 % of its track with the mouse
      const box = await page.locator("#timeline").boundingBox();
      await page.mouse.click(box.x + 0.8 * box.width, box.y + box.height / 2);
      const moved = await page.evaluate(() => fastrodView.frame);
      await waitDrawn(page, moved);
      report.steps.timeline = { frame: moved, gl: await shot("timeline") };
      // orbit: drag across the 3-D view
      const view = await page.locator("#gl").boundingBox();
      let n0 = await drawCount(page);
      await page.mouse.move(view.x + view.width / 2, view.y + view.height / 2);
      await page.mouse.down();
      await page.mouse.move(view.x + view.width / 2 + 160, view.y + view.height / 2 + 40, { steps: 8 });
      await page.mouse.up();
      await drawnSince(page, n0);
      report.steps.orbit = { frame: moved, gl: await shot("orbit") };
      // zoom with the wheel
      n0 = await drawCount(page);
      await page.mouse.move(view.x + view.width / 2, view.y + view.height / 2);
      await page.mouse.wheel(0, -400);
      await drawnSince(page, n0);
      report.steps.zoom = { gl: await shot("zoom") };
      // step with the keyboard and the buttons
      await page.locator("#first").click();
      await page.keyboard.press("ArrowRight");
      await page.keyboard.press("ArrowRight");
      report.steps.keys = { frame: await page.evaluate(() => fastrodView.frame) };
      await page.locator("#next").click();
      report.steps.next = { frame: await page.evaluate(() => fastrodView.frame) };
      // play for a moment, then pause
      await page.locator("#play").click();
      await page.waitForTimeout(700);
      await page.locator("#play").click();
      report.steps.play = { frame: await page.evaluate(() => fastrodView.frame) };
      // hide the first layer with an arm in the legend
      await page.evaluate(() => fastrodView.setFrame(0));
      await waitDrawn(page, 0);
      const before = await shot("legend_before");
      const boxes = page.locator("#legend input[type=checkbox]");
      const n = await boxes.count();
      report.steps.legend = { boxes: n, before };
      if (n > 0) {
        n0 = await drawCount(page);
        await boxes.nth(n - 1).click();
        await drawnSince(page, n0);
        report.steps.legend.after = await shot("legend_after");
        report.steps.legend.hidden = n - 1;
        await boxes.nth(n - 1).click();
      }
      // the decoded positions, for the test to compare with the file's
      report.probes = await page.evaluate(() => {
        const out = [];
        for (let l = 0; l < fastrodView.layers.length; l++) {
          const first = fastrodView.probe(l, 0);
          if (first) out.push({ layer: l, frame0: first, last: fastrodView.probe(l, fastrodView.frames - 1) });
        }
        return out;
      });
    }
    report.console_errors = log.errors;
    report.console_warnings = log.warnings;
    writeFileSync(`${out}/report.json`, JSON.stringify(report, null, 1));
    console.log(`report: ${out}/report.json`);
  }
} finally {
  await browser.close();
}
