/**
 * @file tree-sitter grammar for asmc's `.asm` assemblies and `.rules` packs.
 *
 * It follows grammar/asm.pest, which is the truth about the syntax; each
 * rule below carries the pest rule's name where it has one. Differences,
 * all harmless for highlighting and folding:
 *  - keywords are contextual as in pest: `word` makes a keyword out of an
 *    identifier only where the parse state expects that keyword, so `part`,
 *    `state` or `next` stay names inside rule expressions;
 *  - expressions get and/or/comparison precedence (pest keeps them flat);
 *  - an axis (`+x`) needs no word boundary after it; the next token fails
 *    instead where pest's `!ident_char` would.
 * tools/check_editors.sh holds it to the compiler: every repository file,
 * and mutated copies of them, parse here exactly when they parse there.
 */

/// <reference types="tree-sitter-cli/dsl" />
// @ts-check

const commaSep1 = (rule) => seq(rule, repeat(seq(',', rule)));

module.exports = grammar({
  name: 'asmc',

  // pest's WHITESPACE (with the byte-order mark) and COMMENT.
  extras: ($) => [/\s/, /\uFEFF/, $.comment],

  word: ($) => $.identifier,

  conflicts: ($) => [
    // `use std.a with x = 1, std.b`: after `x = 1` a comma may start another
    // parameter or another rule; one token further tells (pest backtracks).
    [$.rule_use],
  ],

  rules: {
    // file = use_line* ~ (assembly | rule*)
    source_file: ($) =>
      seq(repeat($.use_line), optional(choice($.assembly, repeat1($.rule)))),

    use_line: ($) => seq('use', choice(alias('std', $.std), $.string)),

    // ---- assemblies -----------------------------------------------------

    assembly: ($) =>
      seq('assembly', field('name', $.identifier), '{', repeat($._item), '}'),

    _item: ($) =>
      choice(
        $.title,
        $.units,
        $.connector,
        $.part,
        $.partition,
        $.start,
        $.step,
        $.errors,
        $.render,
        $.check,
        $.symmetry,
      ),

    title: ($) => seq('title', $.string),
    units: ($) => seq('units', $.length_unit),
    length_unit: (_) => choice('mm', 'cm', 'm'),
    connector: ($) =>
      seq('connector', field('kind', $.identifier), 'fits', field('fits', $.identifier)),
    symmetry: ($) => seq('symmetry', 'plane', $.plane_axis, '=', $.quantity),
    plane_axis: (_) => choice('x', 'y', 'z'),

    part: ($) =>
      seq(
        'part',
        field('name', $.identifier),
        optional($.count),
        '{',
        repeat(choice($.shape, $.mesh, $.type_decl, $.material, $.mount)),
        '}',
      ),
    count: ($) => seq('[', $.integer, ']'),
    shape: ($) => seq('shape', choice($.box_shape, $.cylinder_shape, $.sphere_shape)),
    box_shape: ($) =>
      seq('box', '(', $.quantity, ',', $.quantity, ',', $.quantity, ')'),
    cylinder_shape: ($) =>
      seq('cylinder', '(', 'r', ':', $.quantity, ',', 'h', ':', $.quantity, ')'),
    sphere_shape: ($) => seq('sphere', '(', 'r', ':', $.quantity, ')'),
    mesh: ($) => seq('mesh', $.string, optional(seq('node', $.string))),
    type_decl: ($) => seq('type', field('type', $.identifier)),
    material: ($) =>
      seq(
        'material',
        '{',
        repeat(choice($.material_colour, $.material_roughness, $.material_texture, $.material_normal_map)),
        '}',
      ),
    material_colour: ($) => seq(choice('colour', 'color'), $.hex_colour),
    // pest's hex_colour: any word characters after `#`; checking wants six hex digits.
    hex_colour: (_) => /#[A-Za-z0-9_]*/,
    material_roughness: ($) => seq('roughness', $.number),
    material_texture: ($) => seq('texture', $.string),
    material_normal_map: ($) => seq('normal_map', $.string),
    mount: ($) =>
      seq(
        'mount',
        field('name', $.identifier),
        ':',
        field('kind', $.identifier),
        'at',
        $.vec3,
        'facing',
        choice($.axis, $.vec3),
        optional(seq('roll', $.quantity)),
      ),

    partition: ($) =>
      seq('partition', field('name', $.identifier), '{', commaSep1($.instance), '}'),

    start: ($) =>
      seq('start', $.instance, optional(seq('at', $.vec3)), optional($.start_rotation)),
    start_rotation: ($) => seq('rotated', $.quantity, 'about', $.axis),

    step: ($) =>
      seq(
        'step',
        field('name', $.identifier),
        optional($.string),
        optional($.after),
        '{',
        repeat(choice($.mating, $.label)),
        '}',
      ),
    after: ($) => seq('after', commaSep1(field('step', $.identifier))),
    mating: ($) =>
      seq(
        'mount',
        $.mount_ref,
        'on',
        $.mount_ref,
        optional($.turned),
        optional($.occupies),
      ),
    turned: ($) => seq('turned', $.quantity),
    occupies: ($) => seq('occupies', commaSep1($.mount_ref)),
    label: ($) => seq('label', choice($.integer, $.string)),

    errors: ($) =>
      seq(
        'errors',
        '{',
        repeat(choice($.errors_use, $.depth, $.indistinguishable, $.collision)),
        '}',
      ),
    errors_use: ($) => seq('use', commaSep1($.rule_use)),
    depth: ($) => seq('depth', $.quantity),
    indistinguishable: ($) => seq('indistinguishable', $.quantity),
    collision: ($) => seq('collision', $.quantity),
    rule_use: ($) =>
      seq(
        field('pack', $.identifier),
        '.',
        field('rule', $.identifier),
        optional(seq('with', commaSep1($.param_set))),
      ),
    param_set: ($) => seq(field('name', $.identifier), '=', $._value),

    render: ($) =>
      seq(
        'render',
        '{',
        repeat(
          choice(
            $.camera,
            $.image,
            $.samples,
            $.split,
            $.backgrounds,
            $.min_visible,
            $.seed,
          ),
        ),
        '}',
      ),
    camera: ($) => seq('camera', choice($.camera_block, field('name', $.identifier))),
    // camera_block = "{" ~ cam_param* ~ cam_size? ~ cam_param* ~ "}", written
    // so that one token of lookahead decides.
    camera_block: ($) =>
      seq('{', repeat($.camera_param), optional(seq($.camera_size, repeat($.camera_param))), '}'),
    camera_param: ($) => seq($.camera_key, $.number),
    camera_key: (_) => choice('fx', 'fy', 'cx', 'cy'),
    camera_size: ($) => seq('size', $.integer, $._by_integer),
    image: ($) => seq('image', $.integer, $._by_integer),
    // `640 x 480`, or `640x480` (pest's kw_x has no word boundary), where
    // the lexer sees `x480` as one word.
    _by_integer: ($) => choice(seq('x', $.integer), $.x_integer),
    x_integer: (_) => token.immediate(prec(1, /x[0-9]+/)),
    samples: ($) => seq('samples', $.integer, 'per', 'state'),
    split: ($) => seq('split', commaSep1($.split_part)),
    split_part: ($) => seq($.quantity, field('name', $.identifier)),
    backgrounds: ($) => seq('backgrounds', $.string),
    min_visible: ($) => seq('min_visible', $.quantity),
    seed: ($) => seq('seed', $.integer),

    check: ($) =>
      seq('check', '{', repeat(choice($.surface, $.sizes, $.interpenetration)), '}'),
    surface: ($) => seq('surface', $.quantity, optional(seq('or', $.quantity))),
    sizes: ($) => seq('sizes', $.quantity, 'to', $.quantity),
    interpenetration: ($) => seq('interpenetration', $.quantity),

    // ---- rule packs -----------------------------------------------------

    rule: ($) =>
      seq(
        'rule',
        field('name', $.identifier),
        '{',
        repeat(
          choice(
            $.category,
            $.param,
            $.message,
            $.repair,
            $.allow_overlap,
            $.for_clause,
            $.place,
            $.swap,
            $.add,
            $.omit,
            $.early,
          ),
        ),
        '}',
      ),
    category: ($) => seq('category', field('name', $.identifier)),
    param: ($) => seq('param', field('name', $.identifier), '=', $._value),
    message: ($) => seq('message', $.template),
    repair: ($) => seq('repair', $.template),
    allow_overlap: (_) => seq('allow', 'overlap'),
    for_clause: ($) =>
      seq(
        'for',
        field('variable', $.identifier),
        'in',
        $._expression,
        optional(seq('where', $._expression)),
      ),
    place: ($) =>
      seq(
        'place',
        $._expression,
        'on',
        $._expression,
        optional(seq('turned', $._expression, optional(seq('about', $.axis)))),
        optional(seq('flipped', 'about', $.axis)),
      ),
    swap: ($) => seq('swap', $._expression, 'with', $._expression),
    add: ($) => seq('add', $._expression, 'on', $._expression),
    omit: ($) =>
      seq('omit', optional(choice($.integer, seq('until', field('step', $.identifier))))),
    early: (_) => 'early',

    _value: ($) => choice($.value_list, $.quantity, $.string, $.identifier),
    value_list: ($) => seq('[', optional(commaSep1($._value)), ']'),

    _expression: ($) =>
      choice(
        $.unary_expression,
        $.binary_expression,
        $.call,
        $.list,
        $.quantity,
        $.string,
        $.parenthesized_expression,
        $.path,
      ),
    unary_expression: ($) => prec(4, seq('not', $._expression)),
    binary_expression: ($) =>
      choice(
        prec.left(1, seq($._expression, 'or', $._expression)),
        prec.left(2, seq($._expression, 'and', $._expression)),
        prec.left(
          3,
          seq($._expression, choice('==', '!=', '<=', '>=', '<', '>'), $._expression),
        ),
      ),
    call: ($) =>
      seq(
        field('function', $.identifier),
        '(',
        optional(commaSep1(choice($.named_argument, $._expression))),
        ')',
      ),
    named_argument: ($) => seq(field('name', $.identifier), ':', $._expression),
    list: ($) => seq('[', optional(commaSep1($._expression)), ']'),
    parenthesized_expression: ($) => seq('(', $._expression, ')'),
    path: ($) => seq($.identifier, repeat(seq('.', $.identifier))),

    // ---- references, vectors, quantities --------------------------------

    // inst = ident ~ ("[" ~ int ~ "]")?
    instance: ($) => seq(field('part', $.identifier), optional(seq('[', $.integer, ']'))),
    // mref = inst ~ ("." ~ ident)+
    mount_ref: ($) => seq($.instance, repeat1(seq('.', field('member', $.identifier)))),
    vec3: ($) => seq('(', $.quantity, ',', $.quantity, ',', $.quantity, ')'),
    // axis = ("+" | "-") ~ ("x" | "y" | "z")
    axis: (_) => token(/[+-][xyz]/),

    quantity: ($) => seq($.number, optional($.unit)),
    unit: (_) => choice('mm', 'cm', 'deg', 'rad', 'px', 'm', '%'),
    number: (_) => /-?\d+(\.\d+)?([eE][+-]?\d+)?/,
    integer: (_) => /\d+/,

    // string = "\"" ~ (!("\"" | "\\" | "\n") ~ ANY | "\\" ~ ANY)* ~ "\""
    string: ($) =>
      seq('"', repeat(choice($.string_content, $.escape_sequence)), token.immediate('"')),
    // A message or repair string: `{name}` is a placeholder there, `{{`
    // and `}}` literal braces (docs/language.md#messages).
    template: ($) =>
      seq(
        '"',
        repeat(
          choice(
            alias($._template_content, $.string_content),
            alias($._template_brace, $.string_content),
            $.escape_sequence,
            $.placeholder,
            alias(token.immediate(prec(1, choice('{{', '}}'))), $.escape_sequence),
          ),
        ),
        token.immediate('"'),
      ),
    string_content: (_) => token.immediate(prec(1, /[^"\\\n]+/)),
    _template_content: (_) => token.immediate(prec(1, /[^"\\\n{}]+/)),
    // A lone brace is text; `{name}`, `{{` and `}}` are longer and win.
    _template_brace: (_) => token.immediate(prec(1, /[{}]/)),
    // Any character may follow a backslash, a line break too; which escapes
    // mean something is the compiler's business (asm::invalid-escape).
    escape_sequence: (_) => token.immediate(/\\(.|\n)/),
    placeholder: (_) => token.immediate(prec(1, /\{[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*\}/)),

    identifier: (_) => /[A-Za-z_][A-Za-z0-9_]*/,

    // COMMENT = "//" ~ (!"\n" ~ ANY)* | "/*" ~ (!"*/" ~ ANY)* ~ "*/"
    comment: (_) =>
      token(choice(seq('//', /[^\n]*/), seq('/*', /[^*]*\*+([^/*][^*]*\*+)*/, '/'))),
  },
});
