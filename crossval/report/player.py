"""The column's motion, animated in the report: a self-contained offline player.

Inline SVG and a few lines of JavaScript (no library, no network): the sampled angles of the
exact model, the paper's Eq. (41) (on a chain: the consistent cubic) and one engine are
embedded as JSON (decimated to ``FRAME_DT`` and rounded to ``ANGLE_RES`` rad) and drawn
overlaid, the column and the trace of q1(t) with a cursor, with play/pause, a time slider and
one button per case: below flutter, flutter onset, further beyond flutter and, when the suite
has the post-flutter study, its late window. Nothing is simulated: the angles are the stored
trajectories of the suite (``Results.trajectories``) and the post-flutter study's stored
late-window runs (``postflutter/portraits.npz`` in the results folder).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from crossval import plots
from crossval.report.markup import esc, fmt

#: seconds of motion between two frames (25 frames per second of motion: what the eye needs)
FRAME_DT = 0.04
#: angles are stored in units of this (rad): 1e-4 rad is 0.006°, far below a pixel
ANGLE_RES = 1e-4
#: at most this many seconds of motion per case (a late window is cut to its start)
MAX_SECONDS = 30.0
#: the engine shown beside the models, first available of these
ENGINE_PREFERENCE = ("mujoco", "pinocchio", "exudyn-tree", "exudyn", "pybullet")


@dataclass(frozen=True)
class MotionCase:
    """One animated case: ``t`` (n,) s and, per simulator, its absolute link angles ``q``
    (n, N) rad (N = 2: the paper's column)."""

    key: str
    title: str
    note: str
    t: np.ndarray
    q: dict[str, np.ndarray]

    def as_dict(self) -> dict:
        return {"key": self.key, "title": self.title, "note": self.note,
                "t0": round(float(self.t[0]), 6), "dt": FRAME_DT, "n": int(len(self.t)),
                "sims": [{"name": n, "label": plots.label(n), "color": plots.style(n)["color"],
                          "q": [_ints(q[:, j]) for j in range(q.shape[1])]}
                         for n, q in self.q.items()]}


def _ints(x: np.ndarray) -> list[int]:
    return [int(v) for v in np.rint(np.asarray(x) / ANGLE_RES)]


def resample(t: np.ndarray, q: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """q (n, N) sampled at t (n,), linearly interpolated at t_new (k,) -> (k, N)."""
    return np.column_stack([np.interp(t_new, t, q[:, j]) for j in range(q.shape[1])])


def frame_times(t0: float, t1: float) -> np.ndarray:
    """The frame times (k,) s: every FRAME_DT from t0 to t1, at most MAX_SECONDS of them."""
    t1 = min(t1, t0 + MAX_SECONDS)
    return t0 + FRAME_DT * np.arange(int(math.floor((t1 - t0) / FRAME_DT + 1e-9)) + 1)


def engine_of(names) -> str | None:
    """The engine shown beside the models: the first of ENGINE_PREFERENCE in ``names``."""
    return next((e for e in ENGINE_PREFERENCE if e in names), None)


def _from_case(res, case: dict, key: str, what: str) -> MotionCase | None:
    trajs = res.trajectories(case["case"])
    if "exact" not in trajs:
        return None
    model = "paper" if "paper" in trajs else next((m for m in ("consistent", "linear")
                                                   if m in trajs), None)
    names = ["exact"] + [m for m in (model, engine_of(trajs)) if m]
    if len(names) < 2:
        return None
    t_end = min(float(trajs[n].t[-1]) for n in names)
    frames = frame_times(float(trajs["exact"].t[0]), t_end)
    q = {n: resample(trajs[n].t, trajs[n].q, frames) for n in names}
    from crossval.report.sections.cases import case_words
    n_links = trajs["exact"].q.shape[1]
    links = "" if n_links == 2 else f"a chain of {n_links} links, "
    return MotionCase(key, f"{what}: {links}{case_words(case)}",
                      ", ".join(plots.label(n) for n in names), frames, q)


def _postflutter(res) -> MotionCase | None:
    """The first stored late window of the post-flutter study (exact, paper, consistent),
    when the suite asked for that study and it stored portraits (its side file
    ``postflutter/portraits.npz``, read through the results folder)."""
    from crossval.studies.postflutter import PORTRAITS_FILE, portrait_arrays
    if not res.asked("postflutter") or res.studies["postflutter"] is None:
        return None
    study = res.studies["postflutter"]
    if not study.portraits:
        return None
    first = (study.portraits[0].load_ratio, study.portraits[0].a0)
    sel = {p.model: p for p in study.portraits if (p.load_ratio, p.a0) == first
           and p.model in ("exact", "paper", "consistent")}
    if "exact" not in sel or "paper" not in sel:
        return None
    npz = res.study_file("postflutter", PORTRAITS_FILE)
    runs = {n: portrait_arrays(npz, p)[:2] for n, p in sel.items()}
    ratio, a0 = (f"{v:g}" for v in first)
    t0 = float(runs["exact"][0][0])
    frames = frame_times(t0, min(float(t[-1]) for t, _ in runs.values()))
    q = {n: resample(t, y[:, :2], frames) for n, (t, y) in runs.items()}
    return MotionCase("postflutter", f"past flutter: F = {ratio} F_fl, from a = {a0} rad, "
                      f"g = {sel['exact'].g:g} m/s², {fmt(frames[-1] - frames[0])} s from "
                      f"t = {fmt(t0)} s",
                      "exact ODE, the paper's Eq. (41) and the consistent cubic (the "
                      "post-flutter study stores no engine trajectory over this window)",
                      frames, q)


def motion_cases(res) -> list[MotionCase]:
    """A subcritical case (the finished case where Eq. (41) is furthest off), the flutter
    cases at the lowest and the highest load beyond flutter (self-weight first), and the
    post-flutter study's late window when the suite has that study."""
    from crossval.results import to_float
    out = []
    ok = [c for c in res.cases if c.get("status") == "ok"]
    if ok:
        def paper_err(c):
            v = res.metric(c["case"], "paper", "exact", "max_err")
            return v if v is not None and math.isfinite(v) else -1.0
        best = max(ok, key=paper_err)
        mc = _from_case(res, best, "subcritical", "below flutter")
        if mc is not None:
            out.append(mc)
    flut = [c for c in res.cases if c.get("status") == "flutter"
            and math.isfinite(to_float(c.get("load_ratio")))]
    # the lowest load beyond flutter (onset) and the highest, with self-weight if there is any
    pool = sorted([c for c in flut if to_float(c.get("g")) > 0] or flut,
                  key=lambda c: to_float(c.get("load_ratio")))
    picked = pool[:1] + [c for c in pool[-1:] if len(pool) > 1 and
                         to_float(c.get("load_ratio")) > to_float(pool[0].get("load_ratio"))]
    for c, key, what in zip(picked, ("flutter", "beyond"), ("flutter onset", "beyond flutter")):
        mc = _from_case(res, c, key, what)
        if mc is not None:
            out.append(mc)
    pf = _postflutter(res)
    if pf is not None:
        out.append(pf)
    return out


#: the case buttons' labels
BUTTONS = {"subcritical": "below flutter", "flutter": "flutter onset",
           "beyond": "further beyond flutter", "postflutter": "past flutter, late window"}

PLAYER_JS = """(function(){
var root=document.getElementById('player');if(!root)return;
var D=JSON.parse(document.getElementById('player-data').textContent),NS='http://www.w3.org/2000/svg';
var col=root.querySelector('.pl-column'),tr=root.querySelector('.pl-trace'),sl=root.querySelector('.pl-slider'),
 btn=root.querySelector('.pl-play'),lab=root.querySelector('.pl-time'),ttl=root.querySelector('.pl-title'),
 rd=root.querySelector('.pl-readout'),cur=null,c=null,f=0,timer=null,R=D.res;
function el(p,n,a){var e=document.createElementNS(NS,n);for(var k in a)e.setAttribute(k,a[k]);p.appendChild(e);return e;}
function clear(s){while(s.lastChild&&!s.lastChild.hasAttribute('data-keep'))s.removeChild(s.lastChild);}
function load(i){c=D.cases[i];f=0;sl.max=c.n-1;sl.value=0;ttl.textContent=c.title+' ('+c.note+')';
 clear(col);clear(tr);var m=0,N=c.sims[0].q.length,l=2/N;c.l=l;
 c.sims.forEach(function(s){s.q[0].forEach(function(v){m=Math.max(m,Math.abs(v));});});
 var h=110,w=400,sc=(h/2-6)/Math.max(m,1);c.sims.forEach(function(s,k){var p='';for(var j=0;j<c.n;j++)p+=(w*j/(c.n-1)).toFixed(1)+','+(h/2-s.q[0][j]*sc).toFixed(1)+' ';
  el(tr,'polyline',{points:p,fill:'none',stroke:s.color,'stroke-width':k?1:1.6,'stroke-dasharray':k==1?'4 2':''});
  s.g=el(col,'g',{});s.bar=el(s.g,'polyline',{fill:'none',stroke:s.color,'stroke-width':k?0.03:0.05,'stroke-linecap':'round','stroke-linejoin':'round','stroke-dasharray':k==1?'0.08 0.04':''});
  s.dots=[];for(var j=0;j<N;j++)s.dots.push(el(s.g,'circle',{r:N==2?(j?0.05:0.07):0.04,fill:s.color,'fill-opacity':0.55}));});
 var s0=c.sims[0];s0.lab=[];if(N==2){['B (2m)','C (m)'].forEach(function(t){var e=el(col,'text',{'font-size':0.13});e.textContent=t;s0.lab.push(e);});}
 var v=(m*R).toFixed(3);el(tr,'text',{x:3,y:10,'font-size':9,fill:'#555'}).textContent='q1 = +'+v+' rad';
 el(tr,'text',{x:3,y:h-3,'font-size':9,fill:'#555'}).textContent='q1 = -'+v+' rad';
 el(tr,'text',{x:w-3,y:h-3,'font-size':9,fill:'#555','text-anchor':'end'}).textContent='t = '+c.t0.toFixed(0)+' ... '+(c.t0+(c.n-1)*c.dt).toFixed(1)+' s';
 cur=el(tr,'line',{y1:0,y2:h,stroke:'#888','stroke-width':1});
 Array.prototype.forEach.call(root.querySelectorAll('.pl-case'),function(b,j){b.setAttribute('aria-pressed',j==i);});draw();}
function draw(){root.setAttribute('data-frame',f);var t=c.t0+f*c.dt,txt=[],l=c.l;lab.textContent='t = '+t.toFixed(2)+' s';
 c.sims.forEach(function(s){var x=0,y=0,pts='0,0',N=s.q.length;
  for(var j=0;j<N;j++){var a=s.q[j][f]*R;x+=l*Math.sin(a);y-=l*Math.cos(a);pts+=' '+x.toFixed(4)+','+y.toFixed(4);
   s.dots[j].setAttribute('cx',x);s.dots[j].setAttribute('cy',y);
   if(s.lab&&s.lab[j]){var d=x>0?-1:1;s.lab[j].setAttribute('x',x+d*0.12);s.lab[j].setAttribute('y',y);s.lab[j].setAttribute('text-anchor',d<0?'end':'start');}}
  s.bar.setAttribute('points',pts);
  txt.push(s.label+': q1 = '+(s.q[0][f]*R).toFixed(4)+', q'+N+' = '+(s.q[N-1][f]*R).toFixed(4)+' rad');});
 var px=(400*f/(c.n-1)).toFixed(1);cur.setAttribute('x1',px);cur.setAttribute('x2',px);sl.value=f;rd.textContent=txt.join('; ');}
function stop(){if(timer){clearInterval(timer);timer=null;}btn.textContent='Play';}
btn.addEventListener('click',function(){if(timer){stop();return;}if(f>=c.n-1)f=0;btn.textContent='Pause';
 timer=setInterval(function(){if(f>=c.n-1){stop();return;}f++;draw();},1000*c.dt);});
sl.addEventListener('input',function(){f=+sl.value;draw();});
Array.prototype.forEach.call(root.querySelectorAll('.pl-case'),function(b,j){b.addEventListener('click',function(){stop();load(j);});});
load(0);})();"""


def _column_svg() -> str:
    """The drawing area (y up: the group flips the y axis), ground and fixed labels."""
    return ('<svg class="pl-column" viewBox="-2.3 -2.35 4.6 2.7" role="img" '
            'aria-label="the column, drawn from the sampled angles">'
            '<rect data-keep="1" x="-0.6" y="0" width="1.2" height="0.12" fill="#ddd"/>'
            '<line data-keep="1" x1="0" y1="0" x2="0" y2="-2" stroke="#bbb" '
            'stroke-width="0.015" stroke-dasharray="0.05 0.05"/>'
            '<text data-keep="1" x="0.08" y="0.1" font-size="0.13">A</text></svg>')


def render(cases: list[MotionCase]) -> str:
    """The player's HTML (empty when there is nothing to animate)."""
    if not cases:
        return ""
    data = json.dumps({"res": ANGLE_RES, "cases": [c.as_dict() for c in cases]},
                      separators=(",", ":"))
    buttons = "".join(f'<button type="button" class="pl-case" aria-pressed="false">'
                      f"{esc(BUTTONS.get(c.key, c.key))}</button>" for c in cases)
    legend = " ".join(f'<span style="color:{plots.style(n)["color"]}">━ {esc(plots.label(n))}'
                      "</span>" for n in dict.fromkeys(n for c in cases for n in c.q))
    return ('<div id="player" class="player" data-frame="0">'
            f'<div class="pl-controls">{buttons}<button type="button" class="pl-play">Play'
            '</button><input class="pl-slider" type="range" min="0" max="0" value="0" '
            'aria-label="time"><span class="pl-time">t = 0 s</span></div>'
            f'<p class="pl-title note"></p><div class="pl-views">{_column_svg()}'
            '<svg class="pl-trace" viewBox="0 0 400 110" preserveAspectRatio="none" role="img" '
            'aria-label="q1 against time, with the current time"><rect data-keep="1" '
            'width="400" height="110" fill="#fafafa"/></svg></div>'
            f'<p class="note pl-legend">{legend}; right: q1(t) with the current time. On the '
            "two-bar column the masses are 2m at B (large dot) and m at C (small dot); true "
            "angles, no exaggeration.</p>"
            '<p class="note pl-readout"></p>'
            f'<script type="application/json" id="player-data">{data}</script>'
            f"<script>{PLAYER_JS}</script></div>")
