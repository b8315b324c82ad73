// Drives the wearable's phone page in headless Chromium (the system's
// Debian package) as a user would: waits for the building list, types the
// start and the destination, presses Start, and records every text the ARIA
// live region announces until it says "Arrived at ...". Runs the axe-core
// engine on the page before and during the navigation (WCAG 2.0/2.1 A and
// AA). Prints one JSON object; exits 1 when the page fails.
//
//   node check.mjs URL FROM TO
import { chromium } from "playwright-core";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const axePath = require.resolve("axe-core/axe.min.js");
const [url, from, to] = process.argv.slice(2);
const executablePath = process.env.CHROMIUM || "/usr/bin/chromium";

const browser = await chromium.launch({ executablePath, headless: true, args: ["--no-sandbox"] });
const result = { url, violations: [], announcements: [], arrived: false, errors: [] };
try {
  const page = await browser.newPage();
  page.on("pageerror", (e) => result.errors.push(String(e)));
  await page.goto(url);
  // Every text the live region shows, in order.
  await page.exposeFunction("recordAnnouncement", (t) => result.announcements.push(t));
  await page.evaluate(() => {
    const box = document.getElementById("spoken");
    new MutationObserver(() => {
      const t = box.textContent.trim();
      if (t) { window.recordAnnouncement(t); }
    }).observe(box, { childList: true, characterData: true, subtree: true });
  });
  await page.waitForSelector("#building option", { state: "attached" });
  await page.addScriptTag({ path: axePath });
  const audit = async (when) => {
    const r = await page.evaluate(() => axe.run(document, { runOnly: { type: "tag", values: ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa"] } }));
    for (const v of r.violations) {
      result.violations.push({ when, id: v.id, impact: v.impact, help: v.help, nodes: v.nodes.map((n) => n.target.join(" ")) });
    }
  };
  await audit("loaded");
  // The controls by their labels, as a screen reader finds them.
  await page.getByLabel("Where you are now").fill(from);
  await page.getByLabel("Destination").fill(to);
  await page.getByRole("button", { name: "Start navigation" }).click();
  await page.waitForFunction(() => document.getElementById("state").textContent !== "idle");
  await audit("navigating");
  await page.waitForFunction(() => /^Arrived at /.test(document.getElementById("spoken").textContent), null, { timeout: 180000 });
  result.arrived = true;
  result.state = await page.textContent("#state");
} catch (e) {
  result.errors.push(String(e));
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
process.exit(result.violations.length === 0 && result.arrived && result.errors.length === 0 ? 0 : 1);
