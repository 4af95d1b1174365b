// History operations over a MeshEditor's exact change log (the flow, rake and sander tools): undo
// and redo go through the editor, the operation reports the change's memory to the history's
// budget, and when the history drops the operation for its limits the editor forgets its oldest
// change too. An editor that a History records takes no depth limit of its own
// (follow_history), so the history alone decides what can still be undone: with the editor's
// own limit (64) below the history's (256), undoing the 65th-newest operation did nothing while
// the history counted it undone.
//
// Every change the editor commits while it follows a history must be recorded through
// editor_operation, in order: the history's oldest operation of this editor is then the editor's
// oldest change.
//
// Threading: the simulation thread, like the History and the editor.
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "app/history.h"
#include "modeling/flow/mutation.h"

namespace sb::app {

// The editor's own limit while history is set; its default when history is null.
inline void follow_history(modeling::flow::MeshEditor& editor, const History* history) {
  editor.set_max_history(history != nullptr ? std::numeric_limits<std::size_t>::max()
                                            : modeling::flow::EditorParams{}.max_history);
}

// The operation for the change the editor committed last; on_change (may be empty) runs after
// each undo and redo.
inline std::unique_ptr<Operation> editor_operation(std::string label,
                                                   modeling::flow::MeshEditor& editor,
                                                   std::function<void()> on_change = {}) {
  modeling::flow::MeshEditor* e = &editor;
  return make_operation(
      std::move(label),
      [e, on_change] {
        e->redo();
        if (on_change) {
          on_change();
        }
      },
      [e, on_change] {
        e->undo();
        if (on_change) {
          on_change();
        }
      },
      editor.last_change_bytes(), [e] { e->drop_oldest_change(); });
}

}  // namespace sb::app
