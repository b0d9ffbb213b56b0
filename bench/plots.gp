# bench/plots.gp - the plots of bench/run (gnuplot 5).
#   gnuplot -e "d='DATA_DIR'; o='PNG_DIR'; which='NAME'; tsize='1024'" bench/plots.gp
# NAME: frame2d frame3d interp2d interp3d tapehist tapemap workmap workmap3d size clauses.
# Reads the data files bench/run leaves in DATA_DIR; writes PNG_DIR/bench-*.png.

if (!exists("d")) d = "bench-out"
if (!exists("o")) o = d . "/img"
if (!exists("which")) which = "frame2d"
if (!exists("tsize")) tsize = "1024"
if (!exists("t3size")) t3size = "512"

set terminal pngcairo size 1100,700 font "DejaVu Sans,11" enhanced
set grid
set key top left box opaque
set datafile missing "NaN"
fexists(f) = system("test -s '" . f . "' && echo 1 || echo 0") + 0
sel(col, name, v) = (strcol(col) eq name) ? v : NaN

if (which eq "frame2d") {
    f = d . "/frame2d-cpu.dat"
    if (!fexists(f)) { exit }
    set output o . "/bench-frame2d.png"
    set title "2D frame time, CPU backend (median)"
    set logscale xy
    set xlabel "image side N (N² pixels)"
    set ylabel "ms"
    set xtics (256, 512, 1024, 2048, 4096)
    plot f using 2:(sel(1, "text", $3)) with linespoints lw 2 pt 7 title "text, hierarchical", \
         f using 2:(sel(1, "text", $5)) with linespoints lw 2 pt 6 dt 2 title "text, brute force", \
         f using 2:(sel(1, "gears-2d", $3)) with linespoints lw 2 pt 5 title "gears-2d, hierarchical", \
         f using 2:(sel(1, "gears-2d", $5)) with linespoints lw 2 pt 4 dt 2 title "gears-2d, brute force"
}

if (which eq "frame3d") {
    f = d . "/frame3d-cpu.dat"
    if (!fexists(f)) { exit }
    set output o . "/bench-frame3d.png"
    set title "3D frame time, CPU backend (median; w = 1 + 0.3 z)"
    set logscale xy
    set xlabel "volume side N (N³ voxels)"
    set ylabel "ms"
    set xtics (256, 512, 1024, 2048)
    plot f using 2:(sel(1, "architecture", $3)) with linespoints lw 2 pt 7 lc 1 title "architecture, shaded", \
         f using 2:(sel(1, "architecture", $7)) with linespoints lw 2 pt 6 lc 1 dt 2 title "architecture, brute force", \
         f using 2:(sel(1, "gears-3d", $3)) with linespoints lw 2 pt 5 lc 2 title "gears-3d, shaded", \
         f using 2:(sel(1, "gears-3d", $7)) with linespoints lw 2 pt 4 lc 2 dt 2 title "gears-3d, brute force", \
         f using 2:(sel(1, "bear", $3)) with linespoints lw 2 pt 9 lc 3 title "bear, shaded", \
         f using 2:(sel(1, "bear", $7)) with linespoints lw 2 pt 8 lc 3 dt 2 title "bear, brute force"
}

if (which eq "interp2d" || which eq "interp3d") {
    if (which eq "interp2d") { ms = "text gears-2d"; unit = "pixels (N²)" } else { ms = "architecture gears-3d bear"; unit = "voxels (N³)" }
    n = words(ms)
    set output o . "/bench-" . which . ".png"
    set terminal pngcairo size (n == 2 ? 1300 : 1800),650 font "DejaVu Sans,11" enhanced
    set multiplot layout 1, n title "Interpreter overhead (CPU, median frame time): interpreted and compiled brute force vs the hierarchy"
    set logscale xy
    set xlabel unit
    set ylabel "ms"
    set format x "10^{%T}"
    do for [i = 1:n] {
        m = word(ms, i)
        f = d . "/interp-" . m . ".dat"
        set title m
        if (fexists(f)) {
            plot f using 3:4 with linespoints lw 2 pt 7 title "interpreted brute force (--brute)", \
                 f using 3:5 with linespoints lw 2 pt 5 title "compiled C, gcc -O2", \
                 f using 3:6 with linespoints lw 2 pt 9 title "compiled C, gcc -O3 -march=native", \
                 f using 3:7 with linespoints lw 2 pt 11 title "hierarchical (interpreted)"
        }
    }
    unset multiplot
}

if (which eq "tapehist") {
    f1 = d . "/tiles-text-" . tsize . "-l1.txt"
    f2 = d . "/tiles-text-" . tsize . "-l2.txt"
    if (!fexists(f1)) { exit }
    set output o . "/bench-tape-hist.png"
    set terminal pngcairo size 1300,600 font "DejaVu Sans,11" enhanced
    set multiplot layout 1, 2 title "text at " . tsize . "²: tape length of ambiguous tiles (full tape: 6038 clauses)"
    set style fill solid 0.6 border -1
    unset key
    set ylabel "tiles"
    stats f1 using 1 name "A" nooutput
    set title sprintf("64² tiles: mean %.1f ± %.1f (n = %d)", A_mean, A_ssd, A_records)
    set xlabel "clauses"
    bw = 20
    bin(x, w) = w * floor(x / w) + w / 2.0
    set boxwidth 0.9 * bw
    plot f1 using (bin($1, bw)):(1.0) smooth freq with boxes notitle
    stats f2 using 1 name "B" nooutput
    set title sprintf("8² tiles: mean %.1f ± %.1f (n = %d)", B_mean, B_ssd, B_records)
    bw = 2
    set boxwidth 0.9 * bw
    plot f2 using (bin($1, bw)):(1.0) smooth freq with boxes notitle
    unset multiplot
}

if (which eq "tapemap" || which eq "workmap") {
    if (which eq "tapemap") { f = d . "/tiles-text-" . tsize . "-tape.dat" } else { f = d . "/tiles-text-" . tsize . "-work.dat" }
    if (!fexists(f)) { exit }
    set output o . "/bench-" . (which eq "tapemap" ? "tape-map" : "work-map") . ".png"
    set terminal pngcairo size 1000,900 font "DejaVu Sans,11" enhanced
    unset grid
    unset key
    set size ratio -1
    unset xtics
    unset ytics
    set palette rgbformulae 33,13,10
    set object 1 rectangle from graph 0,0 to graph 1,1 behind fillcolor rgb "#f4f4f4" fillstyle solid noborder
    if (which eq "tapemap") {
        set title "text at " . tsize . "²: clauses in the tape each 8² tile's pixels run (blank: decided by intervals)"
        set cblabel "clauses"
        plot f matrix using 1:(-$2):($3 == 0 ? NaN : $3) with image notitle
    } else {
        set title "text at " . tsize . "²: normalized amortized work per pixel (1 = the full tape once)"
        set logscale cb
        set format cb "10^{%T}"
        set cblabel "work / pixel"
        plot f matrix using 1:(-$2):3 with image notitle
    }
}

if (which eq "size") {
    set output o . "/bench-scaling-size.png"
    set title "Cost against size, CPU backend (median frame time)"
    set logscale xy
    set xlabel "samples (N² pixels in 2D, N³ voxels in 3D)"
    set ylabel "ms"
    set key bottom right
    set format x "10^{%T}"
    ms = "text gears-2d architecture gears-3d bear"
    plot for [i = 1:words(ms)] d . "/size-" . word(ms, i) . ".dat" using 1:2 with linespoints lw 2 pt 7 lc i title word(ms, i) . ", hierarchical", \
         for [i = 1:words(ms)] d . "/size-" . word(ms, i) . ".dat" using 1:3 with linespoints lw 2 pt 6 lc i dt 2 title word(ms, i) . ", brute force", \
         x / 1e4 with lines lc rgb "gray" dt 3 title "slope 1"
}

if (which eq "clauses") {
    set output o . "/bench-scaling-clauses.png"
    set title "Cost against clause count: unions of K circles (2D) / spheres (3D), CPU backend"
    set logscale xy
    set xlabel "clauses"
    set ylabel "ms"
    set key bottom right
    set format x "10^{%T}"
    f2 = d . "/union2.dat"
    f3 = d . "/union3.dat"
    plot f2 using 2:3 with linespoints lw 2 pt 7 lc 1 title "2D, hierarchical", \
         f2 using 2:5 with linespoints lw 2 pt 6 lc 1 dt 2 title "2D, brute force", \
         f3 using 2:3 with linespoints lw 2 pt 5 lc 2 title "3D, hierarchical", \
         f3 using 2:5 with linespoints lw 2 pt 4 lc 2 dt 2 title "3D, brute force", \
         x / 10 with lines lc rgb "gray" dt 3 title "slope 1"
}

if (which eq "workmap3d") {
    f = d . "/tiles3d-architecture-" . t3size . "-work.dat"
    if (!fexists(f)) { exit }
    set output o . "/bench-work-map-3d.png"
    set terminal pngcairo size 1000,900 font "DejaVu Sans,11" enhanced
    unset grid
    unset key
    set size ratio -1
    unset xtics
    unset ytics
    set palette rgbformulae 33,13,10
    set title "architecture at " . t3size . "³ (w = 1 + 0.3 z): normalized amortized work per pixel (1 = the full tape once)"
    set logscale cb
    set format cb "10^{%T}"
    set cblabel "work / pixel"
    plot f matrix using 1:(-$2):($3 > 0 ? $3 : NaN) with image notitle
}
