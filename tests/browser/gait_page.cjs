// Loads gait.html in headless Chromium (playwright-core driving Debian's chromium) and reports
// what it showed: the time readout twice, 1 s apart; two screenshots 0.7 s apart; the readout
// after the time slider was moved to the last frame; whether the browser offers WebGL; the
// text of the visible notice that the 3-D view needs WebGL (null if none shows); any page
// errors. MODE `webgl` gives Chromium software WebGL (SwiftShader through ANGLE); `no-webgl`
// leaves SwiftShader out and disables WebGL and the GPU. Prints one JSON line;
// tests/tests/gait_page.rs asserts on it.
//   NODE_PATH=target/node/node_modules node gait_page.cjs PAGE OUT_DIR CHROMIUM MODE
const { chromium } = require('playwright-core');

const ARGS = {
  webgl: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  'no-webgl': ['--no-sandbox', '--disable-webgl', '--disable-3d-apis', '--disable-gpu'],
};

(async () => {
  const [page_path, out, executable, mode] = process.argv.slice(2);
  if (!(mode in ARGS)) throw new Error(`MODE is one of ${Object.keys(ARGS)}, not ${mode}`);
  const browser = await chromium.launch({ executablePath: executable, args: ARGS[mode] });
  const errors = [];
  try {
    const page = await browser.newPage({ viewport: { width: 1240, height: 820 } });
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    await page.goto('file://' + page_path);
    const webgl = await page.evaluate(() => {
      const c = document.createElement('canvas');
      return !!(c.getContext('webgl2') || c.getContext('webgl'));
    });
    // A page that never shows a frame: report what it did show instead of only timing out.
    const shown = await page
      .waitForFunction(() => /frame \d+/.test(document.getElementById('readout').textContent),
        null, { timeout: 10000 })
      .then(() => true, () => false);
    if (!shown) {
      await page.screenshot({ path: `${out}/gait-first.png` });
      const readout = await page.textContent('#readout');
      console.log(JSON.stringify({ webgl, first: readout, errors, never_shown: true }));
      return;
    }
    await page.waitForTimeout(300);
    const first = await page.textContent('#readout');
    await page.waitForTimeout(1000);
    const second = await page.textContent('#readout');
    await page.screenshot({ path: `${out}/gait-first.png` });
    await page.waitForTimeout(700);
    await page.screenshot({ path: `${out}/gait-second.png` });
    const notice = await page.$('#no-webgl');
    const no_webgl = notice && (await notice.isVisible()) ? await notice.innerText() : null;
    // The slider: move to the last frame, the readout follows and playing stops.
    const last = await page.$eval('#time', (s) => {
      s.value = s.max;
      s.dispatchEvent(new Event('input'));
      return Number(s.max);
    });
    await page.waitForTimeout(200);
    const slid = await page.textContent('#readout');
    console.log(JSON.stringify({ webgl, first, second, last, slid, no_webgl, errors }));
  } finally {
    await browser.close();
  }
})().catch((e) => {
  console.error(e);
  process.exit(1);
});
