// Opens a splatdeform --html page in Debian's chromium (headless, software WebGL) through
// playwright-core, waits until the page says its 3D views drew (body[data-viewer]), and prints one
// JSON line: {status, drawn, console_errors, page_errors, seconds}; writes a screenshot.
//   NODE_PATH=.node-tools/node_modules node check_page.cjs PAGE.html SHOT.png [CHROMIUM]
// Run by tests/tools/test_html.cpp; needs scripts/install-deps.sh --with-node-tools.
const { chromium } = require('playwright-core');
const { pathToFileURL } = require('node:url');

async function main() {
const [page_path, shot, exe = '/usr/bin/chromium'] = process.argv.slice(2);
const started = Date.now();
const browser = await chromium.launch({
  executablePath: exe,
  headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
const result = { status: '', drawn: '', console_errors: [], page_errors: [], requests: [] };
try {
  const context = await browser.newContext({ viewport: { width: 1100, height: 1300 } });
  const page = await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') result.console_errors.push(m.text()); });
  page.on('pageerror', (e) => result.page_errors.push(String(e)));
  // Offline: any request leaving the file (http, https) is recorded and refused.
  await page.route(/^https?:/, (route) => { result.requests.push(route.request().url()); route.abort(); });
  await page.goto(pathToFileURL(page_path).href);
  try {
    await page.waitForFunction(() => {
      const s = document.body.dataset.viewer || '';
      return s === 'drawn' || s.startsWith('error') || s === 'no 3D view';
    }, null, { timeout: 120000, polling: 250 });
  } catch (e) {
    result.page_errors.push('timed out waiting for the 3D views: ' + e.message.split('\n')[0]);
  }
  result.status = await page.evaluate(() => document.body.dataset.viewer || '');
  result.drawn = await page.evaluate(() => document.body.dataset.drawnPixels || '');
  await page.screenshot({ path: shot, fullPage: false });
} finally {
  await browser.close();
}
result.seconds = (Date.now() - started) / 1000;
console.log(JSON.stringify(result));
}

main().catch((e) => { console.log(JSON.stringify({ status: 'check failed', page_errors: [String(e)] })); process.exit(1); });
