/* geosense map page: plain JavaScript over the server's own JSON API, Leaflet for the map.
 * Map layers come from the loaded map's geometry (GET v1/maps/{name}/features), so the page
 * needs no tile server. Every value from the server is put in the page as text, never HTML.
 * window.geosense exposes what was drawn (for people in the console and for the tests). */
(function () {
  "use strict";

  const api = (path) => new URL(path, document.baseURI).toString();
  const $ = (sel) => document.querySelector(sel);

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === null || v === undefined) continue;
      if (k === "class") e.className = v;
      else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v);
    }
    for (const c of children) {
      if (c === null || c === undefined) continue;
      e.append(c instanceof Node ? c : document.createTextNode(String(c)));
    }
    return e;
  }

  const fmt = (x, d) => (x === null || x === undefined ? "?" : Number(x).toFixed(d));

  // ---------------------------------------------------------------------------- the map
  const map = L.map("map", { preferCanvas: true, zoomSnap: 0.25, maxZoom: 22 });
  map.attributionControl.setPrefix(false);
  map.attributionControl.addAttribution("© OpenStreetMap contributors");
  map.setView([0, 0], 2);
  L.control.scale({ imperial: false }).addTo(map);

  const base = {
    buildings: L.geoJSON(null, {
      style: { color: "#9e9e9e", weight: 0.6, fillColor: "#cfcfc8", fillOpacity: 0.9 },
      interactive: false,
    }),
    streets: L.geoJSON(null, {
      style: (f) => ({
        color: "#ffffff",
        weight: /^(primary|secondary|tertiary|trunk)/.test(f.properties.highway || "") ? 5 : 3,
        opacity: 1,
      }),
      onEachFeature: (f, layer) => {
        if (f.properties.name) layer.bindTooltip(f.properties.name, { sticky: true });
      },
    }),
    landmarks: L.geoJSON(null, {
      pointToLayer: (f, latlng) =>
        L.circleMarker(latlng, {
          radius: f.properties.is_street ? 2 : 3,
          color: f.properties.is_street ? "#78909c" : "#5c6bc0",
          weight: 1,
          fillOpacity: 0.8,
        }),
      onEachFeature: (f, layer) => {
        layer.bindTooltip(`${f.properties.name} (${f.properties.kind})`);
      },
    }),
  };
  // streets under buildings would hide the outlines; order: streets, buildings, landmarks
  base.streets.addTo(map);
  base.buildings.addTo(map);
  base.landmarks.addTo(map);
  const result = L.layerGroup().addTo(map);
  L.control
    .layers(null, {
      Buildings: base.buildings,
      Streets: base.streets,
      Landmarks: base.landmarks,
      Result: result,
    })
    .addTo(map);

  const state = {
    maps: [],
    indexes: [],
    mapName: null,
    features: { buildings: 0, streets: 0, landmarks: 0 },
    featuresLoaded: 0,
    estimate: null,
    hypotheses: [],
    matched: 0,
    bearingLines: 0,
    photo: null,
    lastAnswer: null,
  };
  window.geosense = { map, state, base, result };

  // ---------------------------------------------------------------------------- requests
  async function getJSON(path) {
    const r = await fetch(api(path), { headers: { Accept: "application/json" } });
    const body = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
    if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
    return body;
  }

  async function post(path, init) {
    const r = await fetch(api(path), { method: "POST", ...init });
    const body = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
    if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
    return body;
  }

  function showError(msg) {
    const box = $("#error");
    box.textContent = msg;
    box.classList.toggle("hidden", !msg);
  }

  async function busy(fn) {
    showError("");
    $("#busy").classList.remove("hidden");
    document.querySelectorAll("button.primary").forEach((b) => (b.disabled = true));
    try {
      await fn();
    } catch (e) {
      showError(e.message);
    } finally {
      $("#busy").classList.add("hidden");
      document.querySelectorAll("button.primary").forEach((b) => (b.disabled = false));
    }
  }

  // ---------------------------------------------------------------------------- map layers
  async function loadFeatures(name, bbox) {
    const q = bbox ? `?bbox=${bbox.map((v) => v.toFixed(6)).join(",")}` : "";
    const fc = await getJSON(`v1/maps/${encodeURIComponent(name)}/features${q}`);
    for (const layer of Object.values(base)) layer.clearLayers();
    const by = { building: [], street: [], landmark: [] };
    for (const f of fc.features) (by[f.properties.layer] || []).push(f);
    base.buildings.addData(by.building);
    base.streets.addData(by.street);
    base.landmarks.addData(by.landmark);
    state.features = {
      buildings: by.building.length,
      streets: by.street.length,
      landmarks: by.landmark.length,
    };
    state.featuresLoaded += 1;
  }

  let partial = false;
  async function selectMap(name) {
    state.mapName = name;
    const info = state.maps.find((m) => m.name === name);
    $("#map-counts").textContent = info
      ? `${info.landmarks} landmarks · ${info.streets} streets · ${info.buildings} buildings`
      : "";
    if (info && info.bbox) {
      const [x0, y0, x1, y1] = info.bbox;
      map.fitBounds([[y0, x0], [y1, x1]], { animate: false });
    }
    try {
      await loadFeatures(name, null);
      partial = false;
    } catch (e) {
      // too many features for one answer: load what is in view, again after each move
      partial = true;
      await loadView();
    }
  }

  async function loadView() {
    if (!partial || !state.mapName) return;
    const b = map.getBounds().pad(0.3);
    try {
      await loadFeatures(state.mapName, [b.getWest(), b.getSouth(), b.getEast(), b.getNorth()]);
      showError("");
    } catch (e) {
      showError(`${e.message}`);
    }
  }
  map.on("moveend", () => { loadView(); });

  // ---------------------------------------------------------------------------- geometry
  const R = 6371008.8;
  const rad = (d) => (d * Math.PI) / 180;
  const deg = (r) => (r * 180) / Math.PI;

  function destination(lat, lon, bearingDeg, distM) {
    const d = distM / R, b = rad(bearingDeg), p1 = rad(lat), l1 = rad(lon);
    const p2 = Math.asin(Math.sin(p1) * Math.cos(d) + Math.cos(p1) * Math.sin(d) * Math.cos(b));
    const l2 = l1 + Math.atan2(Math.sin(b) * Math.sin(d) * Math.cos(p1),
                               Math.cos(d) - Math.sin(p1) * Math.sin(p2));
    return [deg(p2), deg(l2)];
  }

  function distance(lat1, lon1, lat2, lon2) {
    const a = Math.sin(rad(lat2 - lat1) / 2) ** 2 +
      Math.cos(rad(lat1)) * Math.cos(rad(lat2)) * Math.sin(rad(lon2 - lon1) / 2) ** 2;
    return 2 * R * Math.asin(Math.sqrt(a));
  }

  const dotIcon = (cls, lat, lon) =>
    L.divIcon({
      className: "",
      html: `<div class="${cls}" data-lat="${lat}" data-lon="${lon}"></div>`,
      iconSize: [0, 0],
    });

  // ---------------------------------------------------------------------------- sign answers
  function drawEstimate(answer) {
    // answer = {"estimate": <signs locate --json>, "geojson": <--geojson>}
    result.clearLayers();
    state.estimate = null;
    state.hypotheses = [];
    state.matched = 0;
    state.bearingLines = 0;
    state.photo = null;
    state.lastAnswer = answer;
    const est = answer.estimate;
    const feats = answer.geojson.features;
    const bounds = [];
    for (const f of feats.filter((f) => f.properties.role === "hypothesis")) {
      const [lon, lat] = f.geometry.coordinates;
      state.hypotheses.push({ lat, lon, probability: f.properties.probability });
      if (f.properties.rank === 0) continue;
      L.circleMarker([lat, lon], { radius: 6, color: "#f9a825", weight: 2, fillOpacity: 0.3 })
        .bindTooltip(`hypothesis ${f.properties.rank + 1}: p=${fmt(f.properties.probability, 3)}`)
        .addTo(result);
    }
    if ((est.status === "ok" || est.status === "ambiguous") && est.lat != null) {
      state.estimate = { lat: est.lat, lon: est.lon, radius_m: est.radius_m };
      L.circle([est.lat, est.lon], {
        radius: est.radius_m, color: "#d32f2f", weight: 1.5, fillOpacity: 0.12,
      }).addTo(result);
      L.marker([est.lat, est.lon], {
        icon: dotIcon("gs-estimate", est.lat, est.lon), zIndexOffset: 1000,
      }).bindTooltip(`you are here ±${fmt(est.radius_m, 1)} m`).addTo(result);
      bounds.push([est.lat, est.lon]);
      for (const f of feats.filter((f) => f.properties.role === "landmark")) {
        const [lon, lat] = f.geometry.coordinates;
        const p = f.properties;
        const d = distance(est.lat, est.lon, lat, lon);
        // the observed bearing, drawn as far as the landmark, and the line to the landmark
        const tip = destination(est.lat, est.lon, p.bearing_deg, d);
        L.polyline([[est.lat, est.lon], tip], { color: "#00897b", weight: 2, dashArray: "6 4" })
          .bindTooltip(`"${p.text}" seen at ${fmt(p.bearing_deg, 1)}°`).addTo(result);
        L.polyline([[est.lat, est.lon], [lat, lon]], { color: "#00897b", weight: 1, opacity: 0.5 })
          .addTo(result);
        L.marker([lat, lon], { icon: dotIcon("gs-matched", lat, lon) })
          .bindTooltip(`${p.name} (p=${fmt(p.probability, 2)})`).addTo(result);
        state.matched += 1;
        state.bearingLines += 1;
        bounds.push([lat, lon]);
      }
      map.fitBounds(L.latLngBounds(bounds).pad(0.6), { maxZoom: 19, animate: false });
    }
    renderSignsResult(est);
  }

  function renderSignsResult(est) {
    const out = $("#result");
    out.replaceChildren();
    const located = (est.status === "ok" || est.status === "ambiguous") && est.lat != null;
    const cls = est.status === "ok" ? "ok" : "unknown";
    out.append(el("h2", null, "Result"));
    if (located) {
      out.append(el("p", { class: "status " + cls, id: "estimate-text" },
        `${est.status}: ${fmt(est.lat, 6)}, ${fmt(est.lon, 6)} (±${fmt(est.radius_m, 1)} m)` +
        (est.detail ? ` (${est.detail})` : "")));
    } else {
      out.append(el("p", { class: "status " + cls, id: "estimate-text" },
        `${est.status}: ${est.reason || ""}${est.detail ? " (" + est.detail + ")" : ""}`));
    }
    if (est.hypotheses && est.hypotheses.length) {
      out.append(el("h2", null, "Hypotheses"));
      const ol = el("ol", { id: "hypotheses" });
      for (const h of est.hypotheses) {
        ol.append(el("li", null, `p=${fmt(h.probability, 3)} at ${fmt(h.lat, 6)}, ${fmt(h.lon, 6)}` +
          ` ±${fmt(h.radius_m, 1)} m: ${h.landmarks.length} landmark(s)`));
      }
      out.append(ol);
    }
    if (est.associations && est.associations.length) {
      out.append(el("h2", null, "Words"));
      const tb = el("tbody");
      for (const a of est.associations) {
        tb.append(el("tr", null,
          el("td", null, a.text),
          el("td", null, `${fmt(a.bearing_deg, 1)}°`),
          el("td", null, a.status === "matched" ? `→ ${a.name} (p=${fmt(a.probability, 2)})` : a.status)));
      }
      out.append(el("table", { id: "associations" }, tb));
    }
    if (est.images) {
      out.append(el("h2", null, "Read in the photos"));
      const ul = el("ul");
      for (const im of est.images) {
        const lines = (im.lines || []).map((l) => l.text).join(" | ") || "no text found";
        ul.append(el("li", null, `${im.image} (heading ${fmt(im.heading_deg, 1)}°): ${lines}`));
      }
      out.append(ul);
    }
  }

  // ---------------------------------------------------------------------------- photo answers
  function drawPhoto(ctx, indexName) {
    result.clearLayers();
    state.estimate = null;
    state.matched = 0;
    state.bearingLines = 0;
    state.photo = ctx;
    state.lastAnswer = ctx;
    const bounds = [];
    const thumb = (name) =>
      api(`v1/indexes/${encodeURIComponent(indexName)}/photos/${encodeURIComponent(name)}`);
    for (const c of ctx.candidates || []) {
      if (c.lat === null || c.lat === undefined) continue;
      L.circleMarker([c.lat, c.lon], {
        radius: 5, color: c.in_cluster ? "#ef6c00" : "#90a4ae", weight: 2, fillOpacity: 0.5,
      }).bindTooltip(`#${c.rank} ${c.name} (GPS tag)`).addTo(result);
      bounds.push([c.lat, c.lon]);
    }
    for (const r of ctx.refined || []) {
      L.circleMarker([r.lat, r.lon], { radius: 3, color: "#6d4c41", weight: 1, fillOpacity: 1 })
        .bindTooltip(`${r.name} (placed by the scene model)`).addTo(result);
    }
    if (ctx.status === "ok") {
      const u = [ctx.lat, ctx.lon];
      L.marker(u, { icon: dotIcon("gs-user", ctx.lat, ctx.lon), zIndexOffset: 1000 })
        .bindTooltip("the photo was taken here").addTo(result);
      bounds.push(u);
      if (ctx.scene && ctx.scene.lat !== null) {
        const s = [ctx.scene.lat, ctx.scene.lon];
        L.marker(s, { icon: dotIcon("gs-scene", s[0], s[1]) })
          .bindTooltip(`the scene, ${fmt(ctx.distance_m, 1)} m away`).addTo(result);
        L.polyline([u, s], { color: "#ef6c00", weight: 1, dashArray: "3 4" }).addTo(result);
        bounds.push(s);
      }
      if (ctx.heading_deg !== null && ctx.heading_deg !== undefined) {
        const len = Math.max(8, Math.min(60, (ctx.distance_m || 20) * 0.8));
        const tip = destination(ctx.lat, ctx.lon, ctx.heading_deg, len);
        const left = destination(tip[0], tip[1], ctx.heading_deg + 150, len * 0.25);
        const right = destination(tip[0], tip[1], ctx.heading_deg - 150, len * 0.25);
        L.polyline([u, tip], { color: "#6a1b9a", weight: 3 }).addTo(result);
        L.polygon([tip, left, right], { color: "#6a1b9a", weight: 1, fillOpacity: 1 })
          .bindTooltip(`heading ${fmt(ctx.heading_deg, 1)}°`).addTo(result);
        state.bearingLines += 1;
      }
    }
    if (bounds.length) map.fitBounds(L.latLngBounds(bounds).pad(0.3), { maxZoom: 21, animate: false });
    renderPhotoResult(ctx, thumb);
  }

  function renderPhotoResult(ctx, thumb) {
    const out = $("#result");
    out.replaceChildren();
    out.append(el("h2", null, "Result"));
    if (ctx.status === "ok") {
      out.append(el("p", { class: "status ok", id: "photo-text" },
        `ok: taken at ${fmt(ctx.lat, 6)}, ${fmt(ctx.lon, 6)}, heading ${fmt(ctx.heading_deg, 1)}°, ` +
        `scene ${fmt(ctx.distance_m, 1)} m away (${ctx.cluster.inliers}/${ctx.cluster.photos} tags kept)`));
    } else {
      out.append(el("p", { class: "status unknown", id: "photo-text" }, `unknown: ${ctx.reason}`));
    }
    const used = (ctx.candidates || []).filter((c) => c.in_cluster);
    const shown = used.length ? used : ctx.candidates || [];
    if (shown.length) {
      out.append(el("h2", null, used.length ? "Collection photos used" : "Retrieved photos"));
      const grid = el("div", { class: "thumbs", id: "thumbs" });
      for (const c of shown) {
        grid.append(el("figure", null,
          el("img", { src: thumb(c.name), alt: c.name, loading: "lazy",
                      class: "gs-thumb" + (c.in_cluster ? " in-cluster" : "") }),
          el("figcaption", null, `#${c.rank} ${c.name}`)));
      }
      out.append(grid);
    }
  }

  // ---------------------------------------------------------------------------- the forms
  function addObsRow(text, bearing, conf) {
    const tr = el("tr", null,
      el("td", null, el("input", { type: "text", class: "obs-text", value: text || "",
                                   placeholder: "Cafe Java" })),
      el("td", null, el("input", { type: "number", class: "obs-bearing", min: "0", max: "359.9",
                                   step: "any", value: bearing ?? "" })),
      el("td", null, el("input", { type: "number", class: "obs-conf", min: "0", max: "1",
                                   step: "any", value: conf ?? "", placeholder: "1" })),
      el("td", null, el("button", { type: "button", title: "remove",
                                    onclick: () => tr.remove() }, "×")));
    $("#obs-table tbody").append(tr);
  }

  $("#add-obs").addEventListener("click", () => addObsRow());
  addObsRow();
  addObsRow();

  $("#words-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    busy(async () => {
      const observations = [];
      for (const tr of document.querySelectorAll("#obs-table tbody tr")) {
        const text = tr.querySelector(".obs-text").value.trim();
        const b = tr.querySelector(".obs-bearing").value;
        const c = tr.querySelector(".obs-conf").value;
        if (!text && b === "") continue;
        const o = { text, bearing_deg: b === "" ? null : Number(b) };
        if (c !== "") o.confidence = Number(c);
        observations.push(o);
      }
      const body = { map: state.mapName, observations };
      const seed = $("#seed").value;
      if (seed !== "") body.seed = Number(seed);
      const answer = await post("v1/signs/locate?format=both", {
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify(body),
      });
      drawEstimate(answer);
    });
  });

  function dropZone(zone, input, onFiles) {
    zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
    zone.addEventListener("dragleave", () => zone.classList.remove("over"));
    zone.addEventListener("drop", (e) => {
      e.preventDefault();
      zone.classList.remove("over");
      onFiles(Array.from(e.dataTransfer.files));
    });
    input.addEventListener("change", () => onFiles(Array.from(input.files)));
  }

  let signFiles = [];
  dropZone($("#signs-drop"), $("#signs-files"), (files) => {
    signFiles = files.filter((f) => f.type.startsWith("image/") || f.type === "");
    const tb = $("#signs-table tbody");
    tb.replaceChildren();
    for (const f of signFiles) {
      tb.append(el("tr", null, el("td", null, f.name),
        el("td", null, el("input", { type: "number", class: "heading", min: "0", max: "360",
                                     step: "any", placeholder: "EXIF" }))));
    }
  });

  $("#signs-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    busy(async () => {
      if (!signFiles.length) throw new Error("choose one or more photos of signs first");
      const fd = new FormData();
      if (state.mapName) fd.append("map", state.mapName);
      const heads = Array.from(document.querySelectorAll("#signs-table .heading"));
      signFiles.forEach((f, i) => {
        fd.append("photo", f, f.name);
        fd.append("heading_deg", heads[i] ? heads[i].value : "");
      });
      const seed = $("#seed").value;
      if (seed !== "") fd.append("seed", seed);
      drawEstimate(await post("v1/signs/locate-images?format=both", { body: fd }));
    });
  });

  let photoFile = null;
  dropZone($("#photo-drop"), $("#photo-file"), (files) => {
    photoFile = files[0] || null;
    $("#photo-name").textContent = photoFile ? photoFile.name : "";
  });

  $("#photo-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    busy(async () => {
      if (!photoFile) throw new Error("choose a photo first");
      const index = $("#index-select").value;
      if (!index) throw new Error("this server has no photo index");
      const fd = new FormData();
      fd.append("index", index);
      fd.append("photo", photoFile, photoFile.name);
      drawPhoto(await post("v1/photos/locate", { body: fd }), index);
    });
  });

  for (const b of document.querySelectorAll("#tabs button")) {
    b.addEventListener("click", () => {
      for (const x of document.querySelectorAll("#tabs button")) x.classList.toggle("active", x === b);
      for (const f of document.querySelectorAll("form.tab")) {
        f.classList.toggle("hidden", f.dataset.tab !== b.dataset.tab);
      }
    });
  }

  // ---------------------------------------------------------------------------- start
  async function start() {
    const [maps, indexes] = await Promise.all([getJSON("v1/maps"), getJSON("v1/indexes")]);
    state.maps = maps.maps;
    state.indexes = indexes.indexes;
    const ms = $("#map-select");
    for (const m of state.maps) ms.append(el("option", { value: m.name }, m.name));
    ms.addEventListener("change", () => busy(() => selectMap(ms.value)));
    const is = $("#index-select");
    for (const i of state.indexes) is.append(el("option", { value: i.name }, `${i.name} (${i.n_photos} photos)`));
    if (!state.maps.length) $("#map-choice").classList.add("hidden");
    if (state.maps.length) await selectMap(state.maps[0].name);
    document.body.dataset.ready = "1";
  }
  busy(start);
})();
