// Loads gait.html in headless Chromium (playwright-core driving Debian's chromium, software
// WebGL), lets it play, and reports what it showed: the time readout twice, 1 s apart; two
// screenshots 0.7 s apart; the readout after the time slider was moved to the last frame; any
// page errors. Prints one JSON line; tests/tests/gait_page.rs asserts on it.
//   NODE_PATH=target/node/node_modules node gait_page.cjs PAGE OUT_DIR CHROMIUM
const { chromium } = require('playwright-core');

(async () => {
  const [page_path, out, executable] = process.argv.slice(2);
  const browser = await chromium.launch({
    executablePath: executable,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  const errors = [];
  try {
    const page = await browser.newPage({ viewport: { width: 1240, height: 820 } });
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    await page.goto('file://' + page_path);
    await page.waitForFunction(() => /frame \d+/.test(document.getElementById('readout').textContent));
    await page.waitForTimeout(300);
    const first = await page.textContent('#readout');
    await page.waitForTimeout(1000);
    const second = await page.textContent('#readout');
    await page.screenshot({ path: `${out}/gait-first.png` });
    await page.waitForTimeout(700);
    await page.screenshot({ path: `${out}/gait-second.png` });
    // The slider: move to the last frame, the readout follows and playing stops.
    const last = await page.$eval('#time', (s) => {
      s.value = s.max;
      s.dispatchEvent(new Event('input'));
      return Number(s.max);
    });
    await page.waitForTimeout(200);
    const slid = await page.textContent('#readout');
    console.log(JSON.stringify({ first, second, last, slid, errors }));
  } finally {
    await browser.close();
  }
})().catch((e) => {
  console.error(e);
  process.exit(1);
});
