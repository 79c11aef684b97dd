// Opens a Harpia MCAP recording in Foxglove Studio's core (studio-base) inside headless
// Chromium, checks what the viewer made of it and writes a screenshot.
//
//   node shot.mjs RECORDING.mcap OUT.png [--time SECONDS] [--center LAT,LON] [--zoom Z]
//                 [--size 1600x900] [--timeout SECONDS]
//
// Prints one JSON object (what the viewer showed); exit 0 when the map drew the drone's position
// and the recording's features, the status panel shows the mission's messages, and the viewer
// reported no error and no problem with the data; 1 otherwise; 2 for bad arguments.
import { createReadStream, existsSync, statSync } from "node:fs";
import { createServer } from "node:http";
import { dirname, extname, join, normalize, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const here = dirname(fileURLToPath(import.meta.url));
const layoutFile = join(here, "..", "..", "replay", "foxglove_layout.json");
const TYPES = {
  ".html": "text/html",
  ".js": "text/javascript",
  ".wasm": "application/wasm",
  ".png": "image/png",
  ".ttf": "font/ttf",
  ".mcap": "application/octet-stream",
};

function fail(message, code) {
  process.stderr.write(`foxglove-shot: ${message}\n`);
  process.exit(code);
}

function parseArgs(argv) {
  const args = { time: undefined, width: 1600, height: 900, timeoutMs: 90000 };
  const rest = [];
  for (let i = 0; i < argv.length; i += 1) {
    if (argv[i] === "--time") args.time = Number(argv[(i += 1)]);
    else if (argv[i] === "--zoom") args.zoom = Number(argv[(i += 1)]);
    else if (argv[i] === "--center") {
      const m = /^(-?[\d.]+),(-?[\d.]+)$/.exec(argv[(i += 1)] ?? "");
      if (!m) fail("--center: expected LAT,LON", 2);
      args.center = { lat: Number(m[1]), lon: Number(m[2]) };
    } else if (argv[i] === "--size") {
      const m = /^(\d+)x(\d+)$/.exec(argv[(i += 1)] ?? "");
      if (!m) fail("--size: expected WIDTHxHEIGHT", 2);
      args.width = Number(m[1]);
      args.height = Number(m[2]);
    } else if (argv[i] === "--timeout") args.timeoutMs = 1000 * Number(argv[(i += 1)]);
    else rest.push(argv[i]);
  }
  if (rest.length !== 2) fail("usage: node shot.mjs RECORDING.mcap OUT.png [--time S]", 2);
  if (args.time !== undefined && !(args.time >= 0)) fail("--time: expected seconds >= 0", 2);
  if (args.zoom !== undefined && !(args.zoom >= 1 && args.zoom <= 20)) fail("--zoom: expected 1..20", 2);
  [args.recording, args.out] = rest.map((p) => resolve(p));
  if (!existsSync(args.recording) || !statSync(args.recording).isFile())
    fail(`${args.recording}: no such recording`, 2);
  return args;
}

// Serves the page, the npm packages and the recording; answers Range requests, which the
// viewer's remote-file reader uses to read the MCAP summary and chunks.
function serve(recording) {
  const roots = { "/npm/": join(here, "node_modules"), "/": join(here, "page") };
  const server = createServer((req, res) => {
    const path = decodeURIComponent(new URL(req.url, "http://x").pathname);
    let file;
    if (path === "/favicon.ico") {
      res.writeHead(204).end();
      return;
    }
    if (path === "/recording.mcap") file = recording;
    else if (path === "/layout.json") file = layoutFile;
    else {
      const prefix = path.startsWith("/npm/") ? "/npm/" : "/";
      const base = roots[prefix];
      file = normalize(join(base, path.slice(prefix.length)));
      if (!file.startsWith(base)) file = undefined;
    }
    if (!file || !existsSync(file) || !statSync(file).isFile()) {
      res.writeHead(404).end();
      return;
    }
    const size = statSync(file).size;
    const headers = {
      "content-type": TYPES[extname(file)] ?? "application/octet-stream",
      "accept-ranges": "bytes",
      "access-control-allow-origin": "*",
    };
    const range = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range ?? "");
    if (range) {
      const start = range[1] === "" ? Math.max(0, size - Number(range[2])) : Number(range[1]);
      const end = range[1] !== "" && range[2] !== "" ? Math.min(Number(range[2]), size - 1) : size - 1;
      res.writeHead(206, {
        ...headers,
        "content-range": `bytes ${start}-${end}/${size}`,
        "content-length": end - start + 1,
      });
      createReadStream(file, { start, end }).pipe(res);
      return;
    }
    res.writeHead(200, { ...headers, "content-length": size });
    createReadStream(file).pipe(res);
  });
  return new Promise((ok) => server.listen(0, "127.0.0.1", () => ok(server)));
}

// What the page shows, read from its DOM: the map's drawn features, the plots, the status panel.
function readPage() {
  const map = document.querySelector(".leaflet-container");
  const waiting = [...document.querySelectorAll("div")].some(
    (d) => d.textContent === "Waiting for first GPS point...",
  );
  const text = document.body.innerText;
  return {
    errors: self.harpiaErrors ?? [],
    map_panel: map !== null,
    map_has_position: map !== null && !waiting,
    map_vector_paths: document.querySelectorAll(".leaflet-overlay-pane path").length,
    map_point_markers: document.querySelectorAll(".leaflet-marker-pane *, .leaflet-overlay-pane canvas").length,
    plot_canvases: document.querySelectorAll("canvas").length,
    // The Raw Messages panel prints `type "mission_status"` (the paths' labels have `=="`).
    status_shows_mission: /type\s*"mission_(status|summary)"/.test(text),
    status_shows_summary: /type\s*"mission_summary"/.test(text),
    phases_show_planning: /planning/.test(text),
    no_data_source: /No data source|Open data source/i.test(text),
  };
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const server = await serve(args.recording);
  const { port } = server.address();
  const base = `http://127.0.0.1:${port}`;
  const query = new URLSearchParams({ ds: "remote-file", "ds.url": `${base}/recording.mcap` });
  if (args.time !== undefined) query.set("time", new Date(args.time * 1000).toISOString());
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
  const consoleErrors = [];
  const failedRequests = new Set();
  let result;
  try {
    const page = await browser.newPage({ viewport: { width: args.width, height: args.height } });
    page.on("pageerror", (e) => consoleErrors.push(String(e.message)));
    page.on("requestfailed", (r) => {
      const u = new URL(r.url());
      failedRequests.add(`${r.failure()?.errorText ?? "failed"} ${u.host}${u.host === "127.0.0.1:" + port ? u.pathname : ""}`);
    });
    page.on("response", (r) => {
      if (r.status() >= 400) failedRequests.add(`${r.status()} ${new URL(r.url()).pathname}`);
    });
    page.on("console", (m) => {
      if (m.type() !== "error") return;
      // One line per failing host for the map tiles (there are dozens), the whole URL otherwise.
      const where = m.location()?.url ?? "";
      const tile = /^https?:\/\/[^/]*tile\.openstreetmap\.org\//.exec(where);
      consoleErrors.push(`${m.text()} ${tile ? tile[0] : where}`.trim());
    });
    await page.addInitScript((v) => {
      self.HARPIA_VIEW = v;
    }, { center: args.center, zoom: args.zoom });
    await page.goto(`${base}/index.html?${query}`);
    // Bounded wait: until nothing on the page has changed for 5 s with the drone on the map (the
    // viewer loads the file's blocks progressively), or for 15 s without (a file with nothing to
    // draw), or the timeout passes.
    const deadline = Date.now() + args.timeoutMs;
    let seen = await page.evaluate(readPage);
    let last = "";
    let stableSince = Date.now();
    while (Date.now() < deadline) {
      await page.waitForTimeout(500);
      seen = await page.evaluate(readPage);
      const now = JSON.stringify(seen) + (await page.evaluate(() => document.body.innerText.length));
      if (now !== last) {
        last = now;
        stableSince = Date.now();
      } else if (Date.now() - stableSince > (seen.map_has_position ? 5000 : 15000)) break;
    }
    await page.screenshot({ path: args.out });
    // The data source's Problems tab lists what the viewer could not read (a channel schema it
    // rejects, a message that does not parse).
    // (the tab's name carries a count badge when there are problems: "Problems1")
    await page.getByRole("tab", { name: /^Problems/ }).click({ timeout: 10000 });
    await page.waitForTimeout(1000);
    const problems = await page.evaluate(() => {
      const tabs = document.querySelector('[role="tabpanel"]') ?? document.body;
      return tabs.innerText;
    });
    result = {
      ...seen,
      problems_tab: problems.trim().slice(0, 2000),
      no_problems: /No problems/i.test(problems),
      // Tiles come from openstreetmap.org: without internet they fail, and only they may.
      console_errors: [...new Set(consoleErrors)],
      failed_requests: [...failedRequests].sort(),
      screenshot: args.out,
    };
  } finally {
    await browser.close();
    server.close();
  }
  process.stdout.write(JSON.stringify(result, null, 1) + "\n");
  const ok =
    result.errors.length === 0 &&
    result.map_has_position &&
    result.map_vector_paths > 0 &&
    result.status_shows_mission &&
    result.no_problems;
  process.exit(ok ? 0 : 1);
}

main().catch((e) => fail(String(e && e.stack ? e.stack.split("\n")[0] : e), 1));
