// hotswarm explorer: draws what the server's JSON views computed; every state comes from the spec's own apply.
"use strict";

const main = document.getElementById("main");
const statusLine = document.getElementById("status");
let keyHandler = null;

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === "class") node.className = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value);
  }
  for (const child of children.flat()) {
    if (child !== null && child !== undefined) node.append(child instanceof Node ? child : String(child));
  }
  return node;
}

async function api(url) {
  const started = performance.now();
  const response = await fetch(url);
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  statusLine.textContent = `server ${data.server_ms} ms, page ${Math.round(performance.now() - started)} ms`;
  return data;
}

function show(...children) {
  main.replaceChildren(...children.flat().filter(child => child !== null && child !== undefined));
}

function showError(message) {
  show(el("div", { class: "error", id: "error" }, message));
}

function parseHash() {
  const hash = location.hash.replace(/^#/, "") || "/";
  const [path, query] = hash.split("?");
  return { parts: path.split("/").filter(Boolean), params: new URLSearchParams(query || "") };
}

function setHash(hash) {
  history.replaceState(null, "", "#" + hash);
}

// ------------------------------------------------------------------ index

async function showIndex() {
  const data = await api("/api/sources");
  if (data.default && location.hash === "") {
    location.hash = "#/s/" + data.default;
    return;
  }
  const nav = document.getElementById("nav");
  nav.replaceChildren(...(data.explore ? [el("a", { href: "#/explore" }, "explore " + data.explore)] : []));
  show(
    el("h1", {}, "Served"),
    data.sources.length === 0 ? el("p", { class: "hint" }, "Nothing given on the command line.") :
      el("ul", { id: "sources" }, data.sources.map(s => el("li", {}, el("a", { href: "#/s/" + s.id }, s.name), " ", el("span", { class: "hint" }, s.kind)))),
    data.explore ? el("p", {}, el("a", { href: "#/explore", id: "explore-link" }, "Explore " + data.explore + " interactively")) : null,
  );
}

// ------------------------------------------------------------------ node tables

function nodeTable(names, nodes) {
  const fields = [...new Set(nodes.flatMap(node => Object.keys(node.fields)))];
  const head = el("tr", {}, el("th", {}, "field"), names.map((name, i) => el("th", { "data-node": i }, name)));
  const rows = fields.map(field => el("tr", { "data-field": field }, el("th", {}, field),
    nodes.map(node => el("td", { class: "mono" + (node.changed.includes(field) ? " changed" : ""), "data-node": node.node },
      node.fields[field] ?? ""))));
  return el("table", { class: "nodes" }, el("thead", {}, head), el("tbody", {}, rows));
}

function verdictList(verdicts) {
  return el("div", { class: "verdicts" }, verdicts.map(v =>
    el("span", { class: v.holds ? "holds" : "fails", title: v.reason, "data-property": v.property }, (v.holds ? "✓ " : "✗ ") + v.property)));
}

// ------------------------------------------------------------------ a counterexample, step by step

function showCounterexample(id, data, params) {
  const last = data.steps.length - 1;
  let step = Math.min(Math.max(parseInt(params.get("step") || (data.violating_step ?? 0), 10) || 0, 0), last);
  const list = el("ol", { class: "steps", id: "steps" }, data.steps.map(s => {
    const classes = [];
    if (s.step === data.violating_step) classes.push("violating");
    if (data.lasso_start !== null && s.step > data.lasso_start) classes.push("in-loop");
    return el("li", { class: classes.join(" "), "data-step": s.step, onclick: () => select(s.step) },
      el("span", { class: "n" }, s.step), s.event);
  }));
  const detail = el("div", { id: "detail" });
  const diagram = el("div", { class: "diagram", id: "diagram" }, el("p", { class: "hint" }, "drawing the sequence chart…"));
  const loop = data.lasso_start !== null ?
    el("p", { class: "hint" }, `Liveness lasso: steps ${data.lasso_start + 1}..${last} repeat forever.`) : null;
  show(
    el("h1", {}, data.title || id),
    el("p", { class: "summary" + (data.property ? " bad" : ""), id: "summary" }, data.summary),
    loop,
    el("p", { class: "hint" }, "↑/↓ or j/k: previous/next step; Home/End: first/last; v: the violating step. The URL names the step."),
    el("div", { class: "layout" }, el("div", { class: "panel" }, list), el("div", {}, detail, diagram)),
  );

  function select(next) {
    step = Math.min(Math.max(next, 0), last);
    const current = data.steps[step];
    for (const li of list.children) li.classList.toggle("selected", Number(li.dataset.step) === step);
    const selected = list.querySelector(".selected");
    if (selected) selected.scrollIntoView({ block: "nearest" });
    detail.replaceChildren(
      el("div", { class: "panel" },
        el("h2", { id: "step-title" }, `Step ${step} of ${last}: ${current.event}`),
        nodeTable(data.node_names, current.nodes),
        el("h2", {}, "Safety properties at this step"),
        verdictList(current.verdicts)));
    for (const mark of diagram.querySelectorAll(".selected-step")) mark.remove();
    const row = diagram.querySelector(`#step-${step}`);
    if (row && row.getBBox) {
      const box = row.getBBox();
      const svg = diagram.querySelector("svg");
      const mark = document.createElementNS("http://www.w3.org/2000/svg", "rect");
      mark.setAttribute("class", "selected-step");
      const full = svg.viewBox && svg.viewBox.baseVal && svg.viewBox.baseVal.width ? svg.viewBox.baseVal.width : box.width;
      mark.setAttribute("x", 0); mark.setAttribute("y", box.y);
      mark.setAttribute("width", full); mark.setAttribute("height", box.height);
      svg.appendChild(mark);  // over the chart, translucent: the figure paints its own background
      const scale = svg.getBoundingClientRect().height / (svg.viewBox.baseVal.height || svg.getBoundingClientRect().height);
      diagram.scrollTop = Math.max(0, box.y * scale - diagram.clientHeight / 2);  // the chart scrolls, not the page
    }
    setHash(`/s/${id}?step=${step}`);
  }
  keyHandler = event => {
    if (event.key === "ArrowDown" || event.key === "j") select(step + 1);
    else if (event.key === "ArrowUp" || event.key === "k") select(step - 1);
    else if (event.key === "Home") select(0);
    else if (event.key === "End") select(last);
    else if (event.key === "v" && data.violating_step !== null) select(data.violating_step);
    else return;
    event.preventDefault();
  };
  select(step);
  api("/api/chart/" + encodeURIComponent(id)).then(chart => {
    diagram.innerHTML = chart.svg;
    select(step);
  }).catch(error => { diagram.replaceChildren(el("p", { class: "error" }, "no chart: " + error.message)); });
}

// ------------------------------------------------------------------ an audit folder

function showAudit(id, data) {
  const failing = data.checks.filter(c => !c.passed);
  const changes = data.changes.map(c => typeof c === "string" ? c : `${c.key}: ${c.what} ${JSON.stringify(c.before)} → ${JSON.stringify(c.after)} ${c.detail || ""}`);
  show(
    el("h1", {}, "Audit " + (data.summary.profile ? `(${data.summary.profile} profile) ` : "") + data.folder),
    data.report ? el("p", { class: "summary" + (failing.length ? " bad" : ""), id: "summary" },
      failing.length ? `${failing.length} of ${data.checks.length} checks failed` : `all ${data.checks.length} checks passed`,
      data.summary.rules_spec ? `; rules ${data.summary.rules_spec}` : "") :
      el("p", { class: "hint" }, "No JSON report in this folder (hotswarm audit --json FILE writes one); its counterexamples:"),
    changes.length ? el("div", {}, el("h2", {}, "Behavioural diff against the baseline"),
      el("ul", { id: "changes" }, changes.map(text => el("li", { class: "mono" }, text)))) : null,
    data.checks.length ? el("table", { id: "checks" },
      el("thead", {}, el("tr", {}, ["", "group", "check", "what it found", "counterexample"].map(h => el("th", {}, h)))),
      el("tbody", {}, data.checks.map(c => el("tr", { class: c.passed ? "passed" : "failed" },
        el("td", { class: c.passed ? "pass" : "fail" }, c.passed ? "pass" : "FAIL"), el("td", {}, c.group),
        el("td", {}, c.name), el("td", {}, c.message, c.explanation ? el("div", { class: "hint" }, c.explanation) : null),
        el("td", {}, c.counterexample_id ? el("a", { href: "#/s/" + c.counterexample_id }, "open") : (c.counterexample || "")))))) : null,
    el("h2", {}, "Saved counterexamples"),
    data.counterexamples.length ? el("ul", { id: "counterexamples" }, data.counterexamples.map(c =>
      el("li", {}, el("a", { href: "#/s/" + c.id }, c.name)))) : el("p", { class: "hint" }, "none saved"),
  );
}

// ------------------------------------------------------------------ trials and a trial replay

function showTrials(id, data) {
  show(
    el("h1", {}, "Trials " + data.folder),
    el("p", { class: "hint" }, Object.entries(data.parameters).map(([k, v]) => `${k} ${JSON.stringify(v)}`).join(", ")),
    el("table", { id: "trials" },
      el("thead", {}, el("tr", {}, ["#", "environment", "situation", "trial", "rounds", "done"].map(h => el("th", {}, h)))),
      el("tbody", {}, data.trials.map(t => el("tr", {},
        el("td", {}, el("a", { href: `#/trial/${id}/${t.index}` }, t.index)), el("td", {}, t.environment),
        el("td", {}, t.situation), el("td", {}, t.trial), el("td", {}, t.rounds),
        el("td", { class: t.success ? "pass" : "fail" }, t.success ? "yes" : "no"))))));
}

const AGENT_COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"];

function showTrial(id, row, data, params) {
  const scale = Math.max(4, Math.min(24, Math.floor(560 / Math.max(data.width, data.height))));
  const canvas = el("canvas", { id: "grid", width: data.width * scale, height: data.height * scale });
  const slider = el("input", { type: "range", min: 0, max: data.rounds, value: 0, class: "slider", id: "round-slider" });
  const roundLabel = el("span", { id: "round-label" });
  const log = el("ul", { class: "log", id: "log" }, data.events.map(e =>
    el("li", { "data-round": e.round, "data-kind": e.kind, onclick: () => setRound(e.round) }, `round ${e.round}: ${e.text}`)));
  const legend = el("div", { class: "legend" },
    el("span", {}, el("i", { style: "background:#444" }), "obstacle"),
    el("span", {}, el("i", { style: "background:#cfe3f7" }), "visited by then"),
    el("span", {}, el("i", { style: "background:#2e7d32" }), "start"),
    el("span", {}, el("i", { style: "background:#d62728" }), "target"),
    el("span", {}, el("i", { style: "background:#000; border-radius: 6px" }), "Byzantine agent (ringed)"));
  show(
    el("h1", {}, `Trial ${data.index}: ${data.environment}, situation ${data.situation}`),
    el("p", { class: "summary" + (data.success ? "" : " bad") }, `${data.success ? "done" : "not done"} in ${data.rounds} rounds; Byzantine agents ${JSON.stringify(data.byzantine)}`),
    el("div", { class: "grid-wrap" },
      el("div", {}, canvas, legend, el("div", {}, slider, roundLabel)),
      el("div", { class: "panel", style: "min-width: 320px; flex: 1" }, el("h2", {}, "Swarm and consensus events (click to jump)"), log)));
  const context = canvas.getContext("2d");

  function positionAt(track, round) { return track[Math.min(round, track.length - 1)]; }

  function draw(round) {
    context.fillStyle = "#fff";
    context.fillRect(0, 0, canvas.width, canvas.height);
    const visited = new Set();
    for (const track of data.tracks) for (let r = 0; r <= Math.min(round, track.length - 1); r++) visited.add(track[r].join(","));
    for (let r = 0; r < data.height; r++) for (let c = 0; c < data.width; c++) {
      if (data.obstacles[r][c]) context.fillStyle = "#444";
      else if (visited.has(r + "," + c)) context.fillStyle = "#cfe3f7";
      else continue;
      context.fillRect(c * scale, r * scale, scale, scale);
    }
    context.fillStyle = "#2e7d32"; context.fillRect(data.start[1] * scale, data.start[0] * scale, scale, scale);
    context.fillStyle = "#d62728"; context.fillRect(data.target[1] * scale, data.target[0] * scale, scale, scale);
    data.tracks.forEach((track, agent) => {
      const colour = AGENT_COLOURS[agent % AGENT_COLOURS.length];
      context.strokeStyle = colour; context.lineWidth = Math.max(1, scale / 6); context.beginPath();
      for (let r = 0; r <= Math.min(round, track.length - 1); r++) {
        const [y, x] = track[r];
        const px = x * scale + scale / 2, py = y * scale + scale / 2;
        if (r === 0) context.moveTo(px, py); else context.lineTo(px, py);
      }
      context.stroke();
      const [y, x] = positionAt(track, round);
      context.beginPath(); context.fillStyle = colour;
      context.arc(x * scale + scale / 2, y * scale + scale / 2, scale / 2.4, 0, 2 * Math.PI); context.fill();
      if (data.byzantine.includes(agent)) { context.lineWidth = 2; context.strokeStyle = "#000"; context.stroke(); }
    });
  }

  function setRound(round) {
    round = Math.min(Math.max(round, 0), data.rounds);
    slider.value = round;
    roundLabel.textContent = ` round ${round} of ${data.rounds}`;
    for (const li of log.children) {
      const r = Number(li.dataset.round);
      li.className = r === round ? "current" : r < round ? "past" : "future";
    }
    draw(round);
    setHash(`/trial/${id}/${row}?round=${round}`);
  }
  slider.addEventListener("input", () => setRound(Number(slider.value)));
  keyHandler = event => {
    if (event.key === "ArrowRight") setRound(Number(slider.value) + 1);
    else if (event.key === "ArrowLeft") setRound(Number(slider.value) - 1);
    else return;
    event.preventDefault();
  };
  setRound(parseInt(params.get("round") || "0", 10) || 0);
}

// ------------------------------------------------------------------ interactive exploration

async function showExplore(params) {
  const path = (params.get("path") || "").split(".").filter(s => s !== "").map(Number);
  const data = await api("/api/explore?path=" + path.join("."));
  const to = p => "#/explore?path=" + p.join(".");
  show(
    el("h1", {}, "Explore " + data.label),
    el("p", { class: "hint" }, "Each step is the spec's own apply, computed by the server. The URL is the path: share it."),
    el("div", { class: "layout" },
      el("div", { class: "panel" },
        el("h2", {}, `Path (${path.length} steps)`),
        el("ol", { class: "steps", id: "trail" },
          el("li", { "data-depth": 0 }, el("a", { href: to([]) }, "initial state")),
          data.trail.map((label, i) => el("li", { "data-depth": i + 1 }, el("a", { href: to(path.slice(0, i + 1)) }, label)))),
        path.length ? el("button", { id: "back", onclick: () => { location.hash = to(path.slice(0, -1)); } }, "← back") : null),
      el("div", {},
        el("div", { class: "panel" }, el("h2", {}, "State"), nodeTable(data.node_names, data.nodes),
          data.verdicts.length ? el("div", {}, el("h2", {}, "Safety properties"), verdictList(data.verdicts)) : null),
        el("div", { class: "panel" }, el("h2", {}, `Enabled events (${data.enabled.length})`),
          data.enabled.length === 0 ? el("p", { class: "hint" }, "none: a quiet state") :
          el("ul", { class: "events", id: "enabled" }, data.enabled.map(option => el("li", { "data-index": option.index },
            el("a", { href: to(path.concat([option.index])) }, option.event),
            el("span", { class: "leads" }, option.leads_to.length === 0 ? "changes no node" :
              option.leads_to.map(d => `${data.node_names[d.node]}: ${d.changed.join(", ")}`).join("; ")))))))));
}

// ------------------------------------------------------------------ routing

async function route() {
  keyHandler = null;
  const { parts, params } = parseHash();
  try {
    if (parts[0] === "s" && parts[1]) {
      const data = await api("/api/source/" + encodeURIComponent(parts[1]));
      if (data.kind === "counterexample") showCounterexample(parts[1], data, params);
      else if (data.kind === "audit") showAudit(parts[1], data);
      else showTrials(parts[1], data);
    } else if (parts[0] === "trial" && parts[1] && parts[2] !== undefined) {
      const data = await api(`/api/trial/${encodeURIComponent(parts[1])}/${encodeURIComponent(parts[2])}`);
      showTrial(parts[1], parts[2], data, params);
    } else if (parts[0] === "explore") {
      await showExplore(params);
    } else {
      await showIndex();
    }
  } catch (error) {
    showError(error.message);
  }
}

document.addEventListener("keydown", event => { if (keyHandler) keyHandler(event); });
window.addEventListener("hashchange", route);
route();
