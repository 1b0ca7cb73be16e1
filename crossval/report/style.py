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
nav ul{columns:2 14em;padding-left:1.2em;font-size:.9rem}
code,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.85em}
pre{white-space:pre-wrap;background:#f6f6f6;padding:6px}
.note{color:#555;font-size:.9rem}
@media print{
 nav{display:none}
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
