// evr browse: the index table (filters, sorting, state in the #hash) and the instance pages'
// overlay toggles. No libraries and no requests: the data comes from data/index.js.
(function () {
  'use strict';

  // Preferences (overlays, frame size) survive page changes where the browser allows storage
  // for file:// pages; where it does not, the defaults apply.
  function load(key, fallback) {
    try {
      const v = window.localStorage.getItem(key);
      return v === null ? fallback : JSON.parse(v);
    } catch (e) {
      return fallback;
    }
  }
  function save(key, value) {
    try {
      window.localStorage.setItem(key, JSON.stringify(value));
    } catch (e) {
      /* storage unavailable: nothing to keep */
    }
  }

  function initIndex() {
    const data = window.EVR_INDEX;
    const body = document.querySelector('#instances tbody');
    const count = document.getElementById('count');
    if (!data || !body) {
      if (count) count.textContent = 'data/index.js missing';
      return;
    }
    const rows = data.instances;
    rows.forEach(function (r, i) { r.order = i; });
    const selects = {
      split: document.getElementById('f-split'),
      category: document.getElementById('f-category'),
      difficulty: document.getElementById('f-difficulty'),
    };
    const values = { split: data.splits, category: data.categories, difficulty: data.difficulties };
    Object.keys(selects).forEach(function (k) {
      values[k].forEach(function (v) {
        const o = document.createElement('option');
        o.value = v;
        o.textContent = v + ' (' + rows.filter(function (r) { return r[k] === v; }).length + ')';
        selects[k].appendChild(o);
      });
    });
    const text = document.getElementById('f-text');
    const headers = Array.prototype.slice.call(document.querySelectorAll('#instances th[data-key]'));
    const numeric = { visibility: 1, distance: 1, shortest: 1, paths: 1 };

    function readHash() {
      const p = new URLSearchParams(window.location.hash.slice(1));
      return {
        split: p.get('split') || '',
        category: p.get('category') || '',
        difficulty: p.get('difficulty') || '',
        q: p.get('q') || '',
        sort: p.get('sort') || '',
        desc: p.get('desc') === '1',
      };
    }
    let state = readHash();

    function writeHash() {
      const p = new URLSearchParams();
      ['split', 'category', 'difficulty', 'q', 'sort'].forEach(function (k) {
        if (state[k]) p.set(k, state[k]);
      });
      if (state.sort && state.desc) p.set('desc', '1');
      const h = p.toString();
      if (h !== window.location.hash.slice(1)) {
        // replace(), not assignment: a filter change is not a page to go back to.
        window.location.replace('#' + h);
      }
    }

    function syncControls() {
      Object.keys(selects).forEach(function (k) {
        const known = values[k].indexOf(state[k]) >= 0;
        if (!known) state[k] = '';
        selects[k].value = state[k];
      });
      text.value = state.q;
      headers.forEach(function (th) {
        if (th.dataset.key === state.sort) {
          th.setAttribute('aria-sort', state.desc ? 'descending' : 'ascending');
        } else {
          th.removeAttribute('aria-sort');
        }
      });
    }

    function cell(tr, content, cls) {
      const td = document.createElement('td');
      if (cls) td.className = cls;
      if (content instanceof Node) td.appendChild(content);
      else td.textContent = content;
      tr.appendChild(td);
    }

    function render() {
      const q = state.q.trim().toLowerCase();
      const shown = rows.filter(function (r) {
        return (!state.split || r.split === state.split) &&
          (!state.category || r.category === state.category) &&
          (!state.difficulty || r.difficulty === state.difficulty) &&
          (!q || r.id.toLowerCase().indexOf(q) >= 0 || r.house.toLowerCase().indexOf(q) >= 0);
      });
      const key = state.sort;
      if (key) {
        const dir = state.desc ? -1 : 1;
        shown.sort(function (a, b) {
          let c;
          if (numeric[key]) c = a[key] - b[key];
          else c = String(a[key]).localeCompare(String(b[key]));
          return c !== 0 ? dir * c : a.order - b.order;
        });
      }
      const frag = document.createDocumentFragment();
      shown.forEach(function (r) {
        const tr = document.createElement('tr');
        tr.dataset.id = r.id;
        tr.dataset.category = r.category;
        if (r.thumb) {
          const img = document.createElement('img');
          img.src = r.thumb;
          img.alt = '';
          img.loading = 'lazy';
          cell(tr, img, 'thumb');
        } else {
          cell(tr, '', 'thumb');
        }
        const a = document.createElement('a');
        a.href = r.page;
        a.textContent = r.id;
        cell(tr, a);
        cell(tr, r.split);
        cell(tr, r.category);
        cell(tr, r.difficulty, r.difficulty);
        cell(tr, r.visibility.toFixed(3), 'n');
        cell(tr, r.distance.toFixed(2), 'n');
        cell(tr, String(r.shortest), 'n');
        cell(tr, String(r.paths), 'n');
        frag.appendChild(tr);
      });
      body.replaceChildren(frag);
      count.textContent = shown.length + ' of ' + rows.length + ' instances' +
        (data.total > rows.length ? ' (the dataset has ' + data.total + ')' : '');
    }

    function update() {
      writeHash();
      syncControls();
      render();
    }

    Object.keys(selects).forEach(function (k) {
      selects[k].addEventListener('change', function () { state[k] = selects[k].value; update(); });
    });
    text.addEventListener('input', function () { state.q = text.value; update(); });
    document.getElementById('f-reset').addEventListener('click', function () {
      state = { split: '', category: '', difficulty: '', q: '', sort: '', desc: false };
      update();
    });
    headers.forEach(function (th) {
      th.addEventListener('click', function () {
        const k = th.dataset.key;
        if (state.sort === k) state.desc = !state.desc;
        else { state.sort = k; state.desc = false; }
        update();
      });
    });
    window.addEventListener('hashchange', function () {
      state = readHash();
      syncControls();
      render();
    });
    syncControls();
    render();
  }

  function initInstance() {
    const overlays = load('evr-overlays', {});
    document.querySelectorAll('input[data-overlay]').forEach(function (box) {
      const k = box.dataset.overlay;
      if (Object.prototype.hasOwnProperty.call(overlays, k)) box.checked = !!overlays[k];
      const apply = function () { document.body.classList.toggle('hide-' + k, !box.checked); };
      apply();
      box.addEventListener('change', function () {
        apply();
        overlays[k] = box.checked;
        save('evr-overlays', overlays);
      });
    });
    const size = document.getElementById('size');
    if (size) {
      const apply = function () {
        document.body.classList.remove('size-s', 'size-m', 'size-l');
        document.body.classList.add('size-' + size.value);
      };
      const saved = load('evr-size', 'm');
      if (['s', 'm', 'l'].indexOf(saved) >= 0) size.value = saved;
      apply();
      size.addEventListener('change', function () { apply(); save('evr-size', size.value); });
    }
    // ← and → go to the previous and next instance (in the index's table order).
    document.addEventListener('keydown', function (e) {
      if (e.target && /INPUT|SELECT|TEXTAREA/.test(e.target.tagName)) return;
      if (e.altKey || e.ctrlKey || e.metaKey) return;
      const to = e.key === 'ArrowLeft' ? 'prev' : e.key === 'ArrowRight' ? 'next' : null;
      const a = to && document.getElementById(to);
      if (a) window.location.href = a.href;
    });
  }

  const page = document.body.dataset.page;
  if (page === 'index') initIndex();
  else if (page === 'instance') initInstance();
})();
