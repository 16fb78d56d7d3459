// objnav viewer: plain JavaScript, no dependencies. Text is always set with textContent.
"use strict";

const $ = (id) => document.getElementById(id);

function showProblem(text) {
  const box = $("problem");
  if (!box) return;
  box.textContent = text;
  box.classList.toggle("shown", Boolean(text));
}

async function getJson(url) {
  const response = await fetch(url, { cache: "no-store" });
  let body = null;
  try { body = await response.json(); } catch (e) { body = null; }
  if (!response.ok) {
    const err = body && body.error ? `${body.error.code}: ${body.error.message}` : `HTTP ${response.status}`;
    throw new Error(err);
  }
  return body;
}

function cell(row, text) {
  const td = document.createElement("td");
  td.textContent = text === null || text === undefined ? "–" : String(text);
  row.appendChild(td);
  return td;
}

function fmt(value, digits) {
  return typeof value === "number" && isFinite(value) ? value.toFixed(digits) : "–";
}

function lastSegment() {
  const parts = window.location.pathname.split("/").filter(Boolean);
  return decodeURIComponent(parts[parts.length - 1] || "");
}

// -- images: reload one at a time, never piling requests up --------------------------
function imageLoader(img) {
  let busy = false;
  let wanted = null;
  img.addEventListener("load", () => { busy = false; img.dataset.loaded = img.dataset.pending; next(); });
  img.addEventListener("error", () => { busy = false; next(); });
  function next() {
    if (busy || wanted === null) return;
    busy = true;
    img.dataset.pending = wanted.tag;
    img.src = wanted.url;
    wanted = null;
  }
  return (url, tag) => { wanted = { url, tag }; next(); };
}

// -- episode page ----------------------------------------------------------------------
function showFrontiers(decision) {
  const body = $("frontiers").querySelector("tbody");
  body.replaceChildren();
  $("decision-rule").textContent = decision ? `step ${decision.step}, rule: ${decision.rule}` : "(none yet)";
  if (!decision || !decision.frontiers) return;
  for (const f of decision.frontiers) {
    const row = document.createElement("tr");
    if (f.id === decision.chosen) row.classList.add("chosen");
    row.dataset.score = f.score === null || f.score === undefined ? "" : String(f.score);
    cell(row, f.id + (f.id === decision.chosen ? " (chosen)" : ""));
    cell(row, f.rank);
    cell(row, f.utility);
    cell(row, fmt(f.distance_m, 2));
    cell(row, (f.objects || []).join(", "));
    cell(row, f.context);
    cell(row, fmt(f.score, 3));
    body.appendChild(row);
  }
}

function showMetrics(state) {
  const spec = state.spec || {};
  const goal = state.current_goal ? state.current_goal.kind : "–";
  const items = [
    ["scene", spec.scene], ["goal", spec.goal], ["policy", spec.policy], ["step", state.step],
    ["travelled (m)", fmt(state.distance_travelled_m, 2)], ["collisions", state.collisions],
    ["decisions", state.decisions], ["long-term goal", goal], ["last action", state.last_action],
    ["goal seen at step", state.goal_seen_at_step],
  ];
  if (state.result) {
    items.push(["success", state.result.success], ["SPL", fmt(state.result.spl, 3)],
      ["DTG (m)", fmt(state.result.dtg_m, 2)]);
  }
  const box = $("metrics");
  box.replaceChildren();
  for (const [name, value] of items) {
    const span = document.createElement("span");
    span.textContent = `${name}: `;
    const b = document.createElement("b");
    b.textContent = value === null || value === undefined ? "–" : String(value);
    span.appendChild(b);
    box.appendChild(span);
  }
}

async function startReplay(episodeId, loadFrame, loadMap) {
  let recorded;
  try {
    recorded = await getJson(`/viewer/episodes/${encodeURIComponent(episodeId)}/trajectory`);
  } catch (e) {
    showProblem(`no replay: ${e.message}`);
    return;
  }
  const slider = $("replay-step");
  const steps = recorded.frame_keys.length;
  slider.max = String(Math.max(0, steps - 1));
  $("replay").classList.add("shown");
  const show = () => {
    const step = Number(slider.value);
    $("replay-label").textContent = String(step);
    const base = `/viewer/episodes/${encodeURIComponent(episodeId)}`;
    loadFrame(`${base}/frame.png?step=${step}`, `r${step}`);
    loadMap(`${base}/map.png?step=${step}`, `r${step}`);
    const decisions = recorded.decisions.filter((d) => (d.step || 0) <= step);
    showFrontiers(decisions.length ? decisions[decisions.length - 1] : null);
  };
  slider.addEventListener("input", show);
  slider.value = slider.max;
  show();
}

function episodePage() {
  const episodeId = lastSegment();
  $("episode-id").textContent = episodeId;
  const base = `/viewer/episodes/${encodeURIComponent(episodeId)}`;
  const loadFrame = imageLoader($("frame"));
  const loadMap = imageLoader($("map"));
  if (new URLSearchParams(window.location.search).has("replay")) {
    $("status").textContent = "replay";
    startReplay(episodeId, loadFrame, loadMap);
    return;
  }
  const source = new EventSource(`${base}/events`);
  source.onmessage = (message) => {
    const state = JSON.parse(message.data);
    showProblem("");
    document.body.dataset.step = String(state.step);
    document.body.dataset.updates = String(Number(document.body.dataset.updates || 0) + 1);
    $("status").textContent = state.done ? "finished" : "live";
    showMetrics(state);
    showFrontiers(state.decision);
    const tag = `${state.step}-${state.updated_at_s}`;
    if (state.frame_key) loadFrame(`${base}/frame.png?t=${encodeURIComponent(tag)}`, tag);
    loadMap(`${base}/map.png?t=${encodeURIComponent(tag)}`, tag);
  };
  source.addEventListener("problem", (message) => {
    const body = JSON.parse(message.data);
    showProblem(`${body.code}: ${body.message}`);
  });
  source.addEventListener("end", () => {
    source.close();
    $("status").textContent = "finished";
    startReplay(episodeId, loadFrame, loadMap);
  });
  source.onerror = () => { $("status").textContent = "connection lost, retrying…"; };
}

// -- run page --------------------------------------------------------------------------
function markdownTables(markdown) {
  // table_md holds pipe tables and plain lines; each becomes a <table> or a <p>.
  const box = document.createDocumentFragment();
  let table = null;
  for (const line of markdown.split("\n")) {
    if (line.startsWith("|")) {
      if (/^\|[-|\s]+\|$/.test(line)) continue;
      const cells = line.slice(1, -1).split("|").map((c) => c.trim());
      if (!table) { table = document.createElement("table"); box.appendChild(table); }
      const row = document.createElement("tr");
      for (const text of cells) {
        const td = document.createElement(table.rows.length ? "td" : "th");
        td.textContent = text;
        row.appendChild(td);
      }
      table.appendChild(row);
    } else {
      table = null;
      if (line.trim()) { const p = document.createElement("p"); p.textContent = line; box.appendChild(p); }
    }
  }
  return box;
}

function runPage() {
  const runId = lastSegment();
  $("run-id").textContent = runId;
  async function refresh() {
    try {
      const status = await getJson(`/v1/runs/${encodeURIComponent(runId)}`);
      const episodes = await getJson(`/viewer/runs/${encodeURIComponent(runId)}/episodes`);
      showProblem("");
      const share = status.total ? (100 * status.finished) / status.total : 0;
      $("progress").style.width = `${share}%`;
      $("progress-label").textContent =
        `${status.finished} of ${status.total} episodes finished, ${status.remaining_in_queue} queued`;
      document.body.dataset.finished = String(status.finished);
      if (status.table_md) {
        $("summary").classList.remove("muted");
        $("summary").replaceChildren(markdownTables(status.table_md));
      }
      const body = $("episodes").querySelector("tbody");
      body.replaceChildren();
      for (const e of episodes) {
        const row = document.createElement("tr");
        cell(row, e.episode_key);
        cell(row, e.policy);
        cell(row, e.failure_reason ? `system failure: ${e.failure_reason}` : e.success);
        cell(row, fmt(e.spl, 3));
        cell(row, fmt(e.dtg_m, 2));
        cell(row, e.steps);
        const link = document.createElement("a");
        link.href = `/viewer/episodes/${encodeURIComponent(e.episode_id)}?replay=1`;
        link.textContent = "replay";
        cell(row, "").replaceChildren(link);
        body.appendChild(row);
      }
      if (status.finished < status.total) setTimeout(refresh, 2000);
    } catch (e) {
      showProblem(e.message);
      setTimeout(refresh, 5000);
    }
  }
  refresh();
}

// -- index page ------------------------------------------------------------------------
async function indexPage() {
  $("open-run").addEventListener("submit", (event) => {
    event.preventDefault();
    const id = $("run-id").value.trim();
    if (id) window.location.href = `/viewer/runs/${encodeURIComponent(id)}`;
  });
  try {
    const episodes = await getJson("/viewer/api/episodes");
    const body = $("episodes").querySelector("tbody");
    for (const e of episodes) {
      const row = document.createElement("tr");
      const link = document.createElement("a");
      link.href = `/viewer/episodes/${encodeURIComponent(e.episode_id)}` + (e.done ? "?replay=1" : "");
      link.textContent = e.episode_id;
      cell(row, "").replaceChildren(link);
      cell(row, e.spec && e.spec.scene);
      cell(row, e.spec && e.spec.goal);
      cell(row, e.spec && e.spec.policy);
      cell(row, e.step);
      cell(row, e.done ? "finished" : "live");
      body.appendChild(row);
    }
  } catch (e) {
    showProblem(e.message);
  }
}

const pages = { episode: episodePage, run: runPage, index: indexPage };
(pages[document.body.dataset.page] || (() => {}))();
