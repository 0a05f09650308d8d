"""The G-code reader: a part program's words, expressions, control flow and modes read
into a contour (:func:`hydroservo.motion.gcode.interpreter.read_gcode`).

Its modules, each importing only modules below it (the arrows; all of them also import
``state``, ``words`` and ``expressions``)::

    interpreter    Interpreter (the run loop), read_gcode, parse_gcode  -> all below
    codes          G_CODES, M_CODES, MOTIONS; the handlers that set modes
                                                -> compensation, curves, flow, moves
    compensation   G40, G41/G42: cutter radius compensation  -> curves, moves
    flow           O-words, M98/M99, G65 calls               -> fanuc
    system         LinuxCNC's and Fanuc's read-only #s        -> moves
    curves         G2/G3 arcs, G5-G6.2 splines                -> moves
    fanuc          Fanuc macro B: IF, GOTO, WHILE/DO/END, #3000
    moves          end points, feed modes, straight moves, holds
    loops, timing  endless loops refused; what runs outside the contour's timing
    state          ReaderState (what a run knows and changes), ModalState, code tables
    words          lines, words, blocks
    expressions    [ ] expressions, # parameters

The handlers (a code's function, in the families ``codes`` gathers) receive the run's
:class:`~hydroservo.motion.gcode.state.ReaderState` and change it; none imports the
interpreter, which makes the state, passes it, and runs the blocks.
"""
