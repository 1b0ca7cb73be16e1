"""The report's one inline style sheet (screen and print)."""

CSS = """
*{box-sizing:border-box}
html{-webkit-text-size-adjust:100%;text-size-adjust:100%}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif;
 color:#111;background:#fff;margin:0 auto;max-width:1200px;padding:0 12px 48px;line-height:1.45;
 overflow-wrap:anywhere}
h1{font-size:1.6rem;margin:.8em 0 .3em}h2{font-size:1.3rem;margin-top:1.6em;border-bottom:1px solid #ccc}
h3{font-size:1.1rem;margin-top:1.3em}h4,h5,h6{font-size:1rem}
img{max-width:100%;height:auto;display:block}
figure{margin:0 0 10px}figcaption{font-size:.8rem;color:#555}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,460px),1fr));gap:10px 16px;
 align-items:start}
.scroll{overflow-x:auto;-webkit-overflow-scrolling:touch;max-width:100%;margin:6px 0 12px}
table{border-collapse:collapse;font-size:.82rem;font-variant-numeric:tabular-nums}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:right;white-space:nowrap;vertical-align:top}
th{background:#f3f3f3}th:first-child,td:first-child{text-align:left}
table.md td,table.md th{white-space:normal;text-align:left;min-width:7em}
table.kv td{text-align:left;white-space:normal}table.kv td:first-child{white-space:nowrap}
.pass{color:#176b2c}.fail{color:#b42318;font-weight:600}.warn{color:#8a5a00}
#summary-table th{white-space:normal;min-width:4.5em}
.headline{border:1px solid #bbb;border-radius:6px;padding:6px 14px;background:#fafafa}
.headline li{margin:.25em 0}
nav ul{columns:3 13em;padding-left:1.2em;font-size:.9rem;margin:.3em 0}
nav h2.contents{font-size:1.05rem;border:0;margin:1em 0 0}
code,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.85em}
pre{white-space:pre-wrap;background:#f6f6f6;padding:6px}
.note{color:#555;font-size:.9rem}
h1{font-size:1.45rem;margin:.6em 0 .2em}
@media (max-width:600px){h1{font-size:1.2rem}h2{font-size:1.15rem}}.sub{margin:.2em 0 .6em;font-size:.82rem}
.answer{display:grid;grid-template-columns:minmax(0,1fr);gap:4px 18px;align-items:start}
@media (min-width:900px){.answer{grid-template-columns:minmax(0,1.25fr) minmax(0,1fr)}}
.answer-text p{margin:.1em 0 .55em;font-size:.93rem;line-height:1.38}
.answer-fig{margin:0}.answer-fig img{width:100%}
#answer ~ h2,section#answer h2{margin-top:.6em}
.headline-tables{display:flex;flex-wrap:wrap;gap:0 18px}
details{border:1px solid #ddd;border-radius:5px;margin:6px 0;padding:0 10px;background:#fff}
details>summary{cursor:pointer;padding:5px 0;font-size:.92rem;list-style-position:outside;
 margin-left:1em}
details[open]>summary{border-bottom:1px solid #eee;margin-bottom:6px}
details.case>summary small.id{color:#777}
.math{overflow-x:auto;max-width:100%;margin:6px 0}
.eq{display:flex;align-items:center;gap:12px;overflow-x:auto;max-width:100%;margin:8px 0}
.eq math{flex:1 1 auto}.eqno{flex:0 0 auto;color:#333}
math{font-size:1.05em}
sup{line-height:0}
mtable.bmat{border-left:1.4px solid #222;border-right:1.4px solid #222;padding:0 .25em;
 background:linear-gradient(#222,#222) left top/.3em 1.4px no-repeat,
 linear-gradient(#222,#222) left bottom/.3em 1.4px no-repeat,
 linear-gradient(#222,#222) right top/.3em 1.4px no-repeat,
 linear-gradient(#222,#222) right bottom/.3em 1.4px no-repeat}
.player{border:1px solid #ccc;border-radius:6px;padding:6px 10px;background:#fcfcfc}
.pl-controls{display:flex;flex-wrap:wrap;gap:6px;align-items:center}
.pl-controls button{font:inherit;font-size:.85rem;padding:2px 10px}
.pl-case[aria-pressed=true]{background:#234;color:#fff}
.pl-slider{flex:1 1 160px;min-width:120px}
.pl-views{display:grid;grid-template-columns:minmax(0,1fr);gap:8px}
@media (min-width:700px){.pl-views{grid-template-columns:minmax(0,1fr) minmax(0,1.3fr)}}
.pl-column{width:100%;max-height:300px}.pl-trace{width:100%;height:150px}
.pl-readout{font-variant-numeric:tabular-nums;min-height:2.6em}
.figs.one{grid-template-columns:minmax(0,420px)}
@media print{
 nav,.player{display:none}
 details{border:0;padding:0}details>summary{font-weight:600}
 body{max-width:none;padding:0;font-size:10pt}
 .scroll{overflow:visible!important}
 table{font-size:7pt;max-width:100%}
 th,td,#summary-table th{white-space:normal!important;padding:1px 3px;min-width:0}
 figure,table,.headline{break-inside:avoid}
 h1,h2,h3,h4{break-after:avoid}
 section.case{break-before:page}
 a{color:inherit;text-decoration:none}
 .figs{grid-template-columns:1fr 1fr}
}
"""
