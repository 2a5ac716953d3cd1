// The viewer page in a real browser (headless Chromium through
// playwright-core): a replay with the Kinect skeleton, a replay without
// one, a 60-minute replay, and a live stream. Prints each check, ends with "N passed, M
// failed" and exits non-zero on any failure. tools/browser/run.sh starts
// the servers and passes their addresses:
//
//   node check.mjs --replay URL --replay-no-kinect URL --long URL --live URL [--report FILE]
//
// With --report, also report.html opened from disk (FILE: its absolute path).
// Screenshots go to SKELFUSE_BROWSER_SHOTS (default: the system's temp
// folder); with --screenshots DIR also viewer.png (the replay during the
// motion, Kinect shown) and viewer_live.png into DIR.
import { createRequire } from "node:module";
import { mkdirSync, copyFileSync, existsSync } from "node:fs";
import { join } from "node:path";
import { tmpdir } from "node:os";

const cache = process.env.SKELFUSE_BROWSER_CACHE || join(process.env.HOME || "/root", ".cache/skelfuse-browser");
const { chromium } = createRequire(join(cache, "node_modules", "/"))("playwright-core");

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, "")] = process.argv[i + 1];
for (const need of ["replay", "replay-no-kinect", "long", "live"]) {
  if (!args[need]) {
    console.error(`usage: node check.mjs --replay URL --replay-no-kinect URL --long URL --live URL [--screenshots DIR]`);
    process.exit(2);
  }
}
const shots = process.env.SKELFUSE_BROWSER_SHOTS || tmpdir();
mkdirSync(shots, { recursive: true });

let passed = 0, failed = 0;
function check(name, ok, detail = "") {
  if (ok) { passed++; console.log(`ok      ${name}${detail ? `: ${detail}` : ""}`); }
  else { failed++; console.log(`FAILED  ${name}${detail ? `: ${detail}` : ""}`); }
  return ok;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// WebGL without a GPU: SwiftShader, ANGLE's software renderer.
const browser = await chromium.launch({
  executablePath: process.env.SKELFUSE_CHROMIUM || "/usr/bin/chromium",
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
});

// A page that records what went wrong on it: console errors, uncaught
// errors, failed requests, error responses, and any request to another
// origin (refused, so nothing leaves this machine).
async function open(url) {
  const origin = new URL(url).origin;
  const page = await browser.newPage({ viewport: { width: 1400, height: 860 } });
  const problems = [];
  page.on("console", (m) => { if (m.type() === "error") problems.push(`console error: ${m.text()}`); });
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("requestfailed", (r) => {
    // The event stream is cut when the page closes: not a failure.
    if (!r.url().endsWith("/frames")) problems.push(`request failed: ${r.url()} ${r.failure()?.errorText}`);
  });
  page.on("response", (r) => { if (r.status() >= 400) problems.push(`HTTP ${r.status()}: ${r.url()}`); });
  const requested = [];
  await page.route("**/*", (route) => {
    const u = route.request().url();
    requested.push(u);
    if (u.startsWith(`${origin}/`) || u.startsWith("data:")) return route.continue();
    problems.push(`request outside the viewer: ${u}`);
    return route.abort();
  });
  await page.goto(url);
  return { page, problems, requested, origin };
}

const viewer = (page, what) => page.evaluate(`window.skelfuseViewer.${what}`);
const timeText = (page) => page.textContent("#time");
const seconds = (text) => Number.parseFloat(text);
async function scrubTo(page, t) {
  await page.evaluate((t) => {
    const s = document.getElementById("scrub");
    s.value = String(t);
    s.dispatchEvent(new Event("input", { bubbles: true }));
  }, t);
  await page.waitForTimeout(100);
}
const sceneShot = (page, name) => page.locator("#scene").screenshot(name ? { path: join(shots, name) } : {});

async function replay(url, session) {
  console.log(`\nreplay with the Kinect skeleton: ${url}`);
  const { page, problems, requested } = await open(url);
  await page.waitForFunction(() => window.skelfuseViewer && window.skelfuseViewer.ready, null, { timeout: 30000 });
  check("page ready", true);
  const webgl = await viewer(page, "webgl");
  check("a WebGL context draws the scene", /^WebGL2?RenderingContext$/.test(webgl), webgl);
  for (const asset of ["/three.module.min.js", "/OrbitControls.js", "/session.json"]) {
    check(`loaded ${asset} from the viewer`, requested.some((u) => new URL(u).pathname === asset));
  }
  const start = await timeText(page);
  check("starts at session.json's start_s", start === `${session.start_s.toFixed(2)} s`, `${start}, ${session.start_reason}`);
  check("starts after the frames' first instant (not at the plank)", session.start_s > session.fused.time_s[0] + 5,
    `${session.start_s} s vs first ${session.fused.time_s[0]} s`);
  const frames = await viewer(page, "frames");
  check("every frame of session.json loaded", frames === session.fused.time_s.length, `${frames} frames`);
  const sample = await page.evaluate(() => window.skelfuseViewer.sample());
  check("the 3D canvas is not blank", sample.differ > 0.01 * sample.sampled && sample.colours > 10,
    `${sample.differ} of ${sample.sampled} sampled pixels drawn, ${sample.colours} colours, ${sample.width}×${sample.height}`);
  check("the fused skeleton is shown", await viewer(page, "fusedVisible"));
  await sceneShot(page, "replay_start.png");

  // Orbit: a drag turns the view.
  const before = await sceneShot(page);
  const box = await page.locator("#scene").boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width / 2 + 220, box.y + box.height / 2 + 40, { steps: 12 });
  await page.mouse.up();
  await page.waitForTimeout(600);
  const after = await sceneShot(page, "replay_orbited.png");
  check("an orbit drag changes the view", !before.equals(after));
  await page.click("#reset-view");

  // Play and pause.
  await page.click("#play");
  const t0 = seconds(await timeText(page));
  await page.waitForTimeout(1500);
  const t1 = seconds(await timeText(page));
  check("while playing #time advances", t1 - t0 > 0.8 && (await viewer(page, "playing")), `${t0} → ${t1} s in 1.5 s`);
  await page.click("#play");
  const p0 = await timeText(page);
  await page.waitForTimeout(1200);
  const p1 = await timeText(page);
  check("after pausing #time stands still over 1.2 s", p0 === p1 && !(await viewer(page, "playing")), `${p0}, ${p1}`);
  await page.selectOption("#speed", "2");
  await page.click("#play");
  const s0 = seconds(await timeText(page));
  await page.waitForTimeout(1500);
  const s1 = seconds(await timeText(page));
  await page.click("#play");
  check("at 2× it plays twice as fast", s1 - s0 > 2.2, `${s0} → ${s1} s in 1.5 s`);
  await page.selectOption("#speed", "1");

  // Scrubbing anywhere in the session.
  const first = session.fused.time_s[0], last = session.fused.time_s[session.fused.time_s.length - 1];
  for (const t of [75.5, first + 1.25, last - 0.5]) {
    await scrubTo(page, t);
    const shown = await timeText(page);
    check(`scrubbing to ${t.toFixed(2)} s shows it`, shown === `${t.toFixed(2)} s`, shown);
  }
  const ticks = await page.locator("#ticks .tick").count();
  check("the events are marked on the time slider", session.events.length === 0 || ticks > 0,
    `${ticks} ticks for ${session.events.length} events`);

  // The Kinect skeleton follows its checkbox.
  await scrubTo(page, 71.3);
  check("the Kinect checkbox is enabled", await page.isEnabled("#show-kinect"));
  check("the Kinect skeleton is hidden before", !(await viewer(page, "kinectVisible")));
  const hidden = await sceneShot(page);
  await page.check("#show-kinect");
  await page.waitForTimeout(300);
  const shownShot = await sceneShot(page);
  check("checked, the Kinect skeleton is shown", await viewer(page, "kinectVisible"));
  check("checked, the scene looks different", !hidden.equals(shownShot));
  await page.screenshot({ path: join(shots, "viewer.png") });
  await page.uncheck("#show-kinect");
  await page.waitForTimeout(300);
  check("unchecked, it is hidden again", !(await viewer(page, "kinectVisible")));
  check("unchecked, the scene is as before", hidden.equals(await sceneShot(page)));

  // The plot canvas has axes and curves drawn.
  const plotted = await page.evaluate(() => {
    const c = document.getElementById("plot"), d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let drawn = 0;
    for (let i = 3; i < d.length; i += 4 * 5) if (d[i] > 0) drawn++;
    return drawn / (d.length / 20);
  });
  check("the angle plot is drawn", plotted > 0.2, `${(100 * plotted).toFixed(0)} % of its pixels`);
  check("no console error, failed request or error response", problems.length === 0, problems.join("; "));
  await page.close();
}

async function replayWithoutKinect(url) {
  console.log(`\nreplay without kinect_skeleton.csv: ${url}`);
  const { page, problems } = await open(url);
  await page.waitForFunction(() => window.skelfuseViewer && window.skelfuseViewer.ready, null, { timeout: 30000 });
  check("the Kinect checkbox is disabled", !(await page.isEnabled("#show-kinect")));
  const tip = await page.getAttribute("#kinect-toggle", "title");
  check("its tooltip says why", /no kinect_skeleton\.csv/.test(tip || ""), tip);
  check("no console error, failed request or error response", problems.length === 0, problems.join("; "));
  await page.close();
}

async function long(url) {
  console.log(`\na 60-minute replay: ${url}`);
  const started = Date.now();
  const { page, problems } = await open(url);
  await page.waitForFunction(() => window.skelfuseViewer && window.skelfuseViewer.ready, null, { timeout: 60000 });
  const took = (Date.now() - started) / 1000;
  const frames = await viewer(page, "frames"), [first, last] = await viewer(page, "span");
  check("an hour at 50 Hz loads", frames === 180000 && last - first > 3599, `${frames} frames over ${(last - first).toFixed(0)} s, ready in ${took.toFixed(1)} s`);
  check("and within 20 s", took < 20, `${took.toFixed(1)} s`);
  await scrubTo(page, 3000.25);
  check("scrubbing to 3000.25 s shows it", (await timeText(page)) === "3000.25 s", await timeText(page));
  await page.selectOption("#window", "0");
  await page.click("#play");
  const t0 = seconds(await timeText(page));
  await page.waitForTimeout(1500);
  const t1 = seconds(await timeText(page));
  await page.click("#play");
  check("it plays with the whole hour plotted", t1 - t0 > 0.8, `${t0} → ${t1} s in 1.5 s`);
  await page.screenshot({ path: join(shots, "long.png") });
  check("no console error, failed request or error response", problems.length === 0, problems.join("; "));
  await page.close();
}

async function live(url) {
  console.log(`\nlive: ${url}`);
  const { page, problems } = await open(url);
  await page.waitForFunction(() => window.skelfuseViewer && window.skelfuseViewer.ready, null, { timeout: 60000 });
  check("live page ready (frames arrived)", (await viewer(page, "mode")) === "live");
  const f0 = await viewer(page, "frames"), t0 = seconds(await timeText(page));
  await page.waitForTimeout(1500);
  const f1 = await viewer(page, "frames"), t1 = seconds(await timeText(page));
  check("frames keep arriving", f1 > f0, `${f0} → ${f1} frames`);
  check("#time advances, following the stream", t1 - t0 > 0.8, `${t0} → ${t1} s in 1.5 s`);
  const sample = await page.evaluate(() => window.skelfuseViewer.sample());
  check("the 3D canvas is not blank", sample.differ > 0.01 * sample.sampled, `${sample.differ} of ${sample.sampled} sampled pixels`);
  await page.click("#play");
  const p0 = await timeText(page);
  await page.waitForTimeout(1200);
  const p1 = await timeText(page), f2 = await viewer(page, "frames");
  check("paused, #time stands still while frames still come", p0 === p1 && f2 > f1, `${p0}, ${p1}; ${f2} frames`);
  const [first] = await viewer(page, "span");
  const back = Math.ceil((first + 0.5) * 100) / 100;
  await scrubTo(page, back);
  const shown = await timeText(page);
  check("scrubbing back within the buffer shows that instant", shown === `${back.toFixed(2)} s`, shown);
  await page.click("#play");
  await page.waitForTimeout(500);
  const [, newest] = await viewer(page, "span");
  const now = await viewer(page, "time");
  check("play follows the newest frame again", newest - now < 0.5, `${now.toFixed(2)} s, newest ${newest.toFixed(2)} s`);
  check("the Kinect checkbox is disabled live", !(await page.isEnabled("#show-kinect")));
  await page.screenshot({ path: join(shots, "viewer_live.png") });
  check("no console error, failed request or error response", problems.length === 0, problems.join("; "));
  await page.close();
}

// report.html opened from disk, as a clinician double-clicks it: every
// figure shows, nothing is fetched (its own file and data: URLs only), no
// console error (a blocked request would be one), and it prints on A4.
async function report(path) {
  const page = await browser.newPage({ viewport: { width: 1100, height: 900 } });
  const problems = [];
  const self = `file://${path}`;
  page.on("console", (m) => { if (m.type() === "error") problems.push(`console error: ${m.text()}`); });
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("requestfailed", (r) => problems.push(`request failed: ${r.url()}`));
  page.on("request", (r) => {
    const u = r.url();
    if (u !== self && !u.startsWith("data:")) problems.push(`request: ${u}`);
  });
  await page.goto(self);
  const figures = await page.$$eval("figure img", (imgs) => imgs.map((i) => [i.complete, i.naturalWidth]));
  check("report.html: every figure decoded", figures.length === 3 && figures.every(([done, w]) => done && w > 0),
    JSON.stringify(figures));
  const tables = await page.$$eval("table", (t) => t.length);
  check("report.html: its tables are tables", tables >= 3, `${tables} tables`);
  const pdf = await page.pdf({ format: "A4", preferCSSPageSize: true, printBackground: true });
  const pages = (pdf.toString("latin1").match(/\/Type\s*\/Page[^s]/g) || []).length;
  check("report.html prints on A4", pages >= 2 && pages <= 12, `${pages} pages, ${(pdf.length / 1e6).toFixed(1)} MB`);
  await page.screenshot({ path: join(shots, "report.png") });
  check("report.html: nothing fetched, no console error", problems.length === 0, problems.join("; "));
  await page.close();
}

try {
  if (args.report) await report(args.report);
  const session = await (await fetch(`${args.replay.replace(/\/$/, "")}/session.json`)).json();
  await replay(args.replay, session);
  await replayWithoutKinect(args["replay-no-kinect"]);
  await long(args.long);
  await live(args.live);
} catch (e) {
  check("the checks ran to their end", false, e.stack || String(e));
} finally {
  await browser.close();
}
if (args.screenshots) {
  mkdirSync(args.screenshots, { recursive: true });
  for (const name of ["viewer.png", "viewer_live.png", "report.png"]) {
    if (existsSync(join(shots, name))) copyFileSync(join(shots, name), join(args.screenshots, name));
  }
  console.log(`screenshots: ${join(args.screenshots, "viewer.png")}, viewer_live.png`);
}
console.log(`\nscreenshots in ${shots}`);
console.log(`browser: ${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
