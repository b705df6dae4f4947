; Generated from ../highlights.scm by tools/check_editors.sh, with Helix's capture names.
; Highlights for asmc (.asm assemblies, .rules packs), with the capture
; names of nvim-treesitter and Zed; helix/highlights.scm is this file with
; Helix's names, derived by tools/check_editors.sh. `tree-sitter test` checks
; the captures against test/highlight/. No two patterns capture one node, so
; the editors' different rules for which pattern wins do not matter.

(comment) @comment

; ---- keywords -----------------------------------------------------------

["use" "assembly" "rule"] @keyword

[
  "title" "units" "connector" "fits" "symmetry" "plane"
  "part" "shape" "mesh" "node" "type" "mount" "at" "facing" "roll"
  "material" "colour" "color" "roughness" "texture" "normal_map"
  "partition" "start" "rotated" "about"
  "step" "after" "on" "turned" "occupies" "label"
  "errors" "with" "depth" "indistinguishable" "collision"
  "render" "camera" "size" "image" "samples" "per" "state"
  "split" "backgrounds" "min_visible" "seed"
  "check" "surface" "sizes" "to" "interpenetration"
  "category" "param" "message" "repair" "allow" "overlap"
  "place" "flipped" "swap" "add" "omit" "until"
] @keyword

["for" "in" "where"] @keyword.control.repeat

(early) @keyword

["not" "and" "or"] @keyword.operator

["==" "!=" "<=" ">=" "<" ">" "="] @operator

; shapes and camera settings read as built-ins
["box" "cylinder" "sphere"] @function.builtin
["r" "h"] @variable.other.member
(camera_key) @variable.other.member
(std) @namespace

; ---- definitions and references -----------------------------------------

(assembly name: (identifier) @type)
(part name: (identifier) @type)
(partition name: (identifier) @type)
(rule name: (identifier) @function)
(step name: (identifier) @label)
(after step: (identifier) @label)
(omit step: (identifier) @label)
(mount name: (identifier) @variable.other.member)
(mount kind: (identifier) @type)
(connector kind: (identifier) @type)
(connector fits: (identifier) @type)
(type_decl type: (identifier) @type)
(category name: (identifier) @constant)
(camera name: (identifier) @constant)
(split_part name: (identifier) @constant)
(param name: (identifier) @variable.parameter)
(param_set name: (identifier) @variable.parameter)
(rule_use pack: (identifier) @namespace)
(rule_use rule: (identifier) @function)
(for_clause variable: (identifier) @variable)
(path (identifier) @variable)
(call function: (identifier) @function)
(named_argument name: (identifier) @variable.parameter)
(instance part: (identifier) @type)
(mount_ref member: (identifier) @variable.other.member)

; ---- literals ------------------------------------------------------------

[(string) (template)] @string
(escape_sequence) @constant.character.escape
(placeholder) @string.special
[(number) (integer) (x_integer)] @constant.numeric
(unit) @type.builtin
(length_unit) @type.builtin
[(axis) (plane_axis)] @constant.builtin
(hex_colour) @constant
(image "x" @punctuation.delimiter)
(camera_size "x" @punctuation.delimiter)

; ---- punctuation -------------------------------------------------------------

["{" "}" "(" ")" "[" "]"] @punctuation.bracket
["," "." ":"] @punctuation.delimiter
